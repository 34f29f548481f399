"""Child process of test_params_ros.py: reads every parameter of running nodes over DDS.

Run as ``python ros_get_params.py /a/tracker /a/other ...``.  For each fully qualified node
name it calls ``<node>/list_parameters`` and then ``<node>/get_parameters``
(``rcl_interfaces/srv/ListParameters``, ``GetParameters``) and prints one line
``RESULT {"<node>": {"<name>": value, ...}, ...}`` (a node that did not answer within the
timeout maps to null), then exits.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

TIMEOUT_S = 60.0


def _value(pv: Any) -> Any:
    """The Python value of an ``rcl_interfaces/ParameterValue``."""
    from rcl_interfaces.msg import ParameterType as T

    fields = {
        T.PARAMETER_BOOL: "bool_value",
        T.PARAMETER_INTEGER: "integer_value",
        T.PARAMETER_DOUBLE: "double_value",
        T.PARAMETER_STRING: "string_value",
        T.PARAMETER_BOOL_ARRAY: "bool_array_value",
        T.PARAMETER_INTEGER_ARRAY: "integer_array_value",
        T.PARAMETER_DOUBLE_ARRAY: "double_array_value",
        T.PARAMETER_STRING_ARRAY: "string_array_value",
    }
    if pv.type not in fields:
        return None
    value = getattr(pv, fields[pv.type])
    return list(value) if pv.type >= T.PARAMETER_BYTE_ARRAY else value


def main(names: list[str]) -> int:
    import rclpy
    from rcl_interfaces.srv import GetParameters, ListParameters

    rclpy.init()
    node = rclpy.create_node("ppf_tma_get_params")
    out: dict[str, dict[str, Any] | None] = {}
    deadline = time.monotonic() + TIMEOUT_S
    try:
        for fqn in names:
            lister = node.create_client(ListParameters, f"{fqn}/list_parameters")
            getter = node.create_client(GetParameters, f"{fqn}/get_parameters")
            out[fqn] = None
            left = deadline - time.monotonic()
            if not (lister.wait_for_service(left) and getter.wait_for_service(left)):
                continue
            listed = lister.call_async(ListParameters.Request())
            rclpy.spin_until_future_complete(node, listed, timeout_sec=10.0)
            if listed.result() is None:
                continue
            params = sorted(listed.result().result.names)
            got = getter.call_async(GetParameters.Request(names=params))
            rclpy.spin_until_future_complete(node, got, timeout_sec=10.0)
            if got.result() is not None:
                out[fqn] = {n: _value(v) for n, v in zip(params, got.result().values, strict=True)}
        print("RESULT " + json.dumps(out), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
