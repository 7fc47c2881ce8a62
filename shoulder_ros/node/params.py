"""The parameters of ``stability_node``: the table and the validation of :mod:`shoulder_ros.runtime`.

The table, its checks, the model and stream built from a set of values and the policies shared
with ``bag process`` (the unknown-parameter messages, the marker schedule, the diagnostics
status) live in the ROS-free module :mod:`shoulder_ros.runtime`; this module gives the node's
code and its tests the same names.
"""

from __future__ import annotations

from ..runtime import (BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, LOCK_PARAM, LOCKABLE, MAX_WRENCH_POINT_M,
                       MODEL_SETTING_PARAMS, NODE_NAME, PARAMS, PARAMS_BY_NAME, ROS_OWN_PARAMETERS, STRING,
                       STRING_ARRAY, TYPES, MarkerSchedule, ParamSpec, check_parameters, check_type, check_value,
                       diagnostics_status, is_read_only, model_from_parameters, model_overrides,
                       node_parameters_from_file, stream_from_parameters, undeclared, undeclared_change_message,
                       unknown_parameters_error)

__all__ = ['ParamSpec', 'PARAMS', 'PARAMS_BY_NAME', 'NODE_NAME', 'MODEL_SETTING_PARAMS', 'LOCK_PARAM', 'LOCKABLE',
           'MAX_WRENCH_POINT_M', 'ROS_OWN_PARAMETERS', 'TYPES', 'DOUBLE', 'INTEGER', 'STRING', 'BOOL',
           'DOUBLE_ARRAY', 'STRING_ARRAY', 'check_value', 'check_type', 'check_parameters', 'is_read_only',
           'node_parameters_from_file', 'model_from_parameters', 'model_overrides', 'stream_from_parameters',
           'undeclared', 'unknown_parameters_error', 'undeclared_change_message', 'MarkerSchedule',
           'diagnostics_status']
