"""Alias of :mod:`controller.config.schema` (the YAML schema helpers), kept for old imports."""

from __future__ import annotations

from controller.config.schema import (
    ExpressionError,
    Problems,
    check_bool,
    check_list,
    check_mapping,
    check_number,
    check_str,
    check_vector,
    eval_number,
    is_number_expression,
    join_path,
    numbers_in,
    parse_yaml,
    with_lines,
)

__all__ = [
    "ExpressionError",
    "Problems",
    "check_bool",
    "check_list",
    "check_mapping",
    "check_number",
    "check_str",
    "check_vector",
    "eval_number",
    "is_number_expression",
    "join_path",
    "numbers_in",
    "parse_yaml",
    "with_lines",
]
