"""Child process of test_params_types_ros.py: parameter services of a running node, as
``ros2 param get`` and ``ros2 param set`` call them.

``python ros_param_calls.py NODE OPS`` runs the JSON list *OPS* in order against the node's
``get_parameters`` and ``set_parameters`` services (``rcl_interfaces/srv``): ``["get", [NAME,
...]]`` gives each parameter's type name and value, ``["set", NAME, TYPE, VALUE]`` sends one
``SetParameters`` request with that ``ParameterValue`` type (``integer``, ``double``,
``string``, ``integer_array``, ...), as ``ros2 param set NODE NAME VALUE`` does after typing
VALUE by YAML, and gives ``successful`` and ``reason``.  It prints one line ``RESULT [...]``
(one entry per operation) and exits.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

TIMEOUT_S = 60.0
TYPES = {
    "bool": (1, "bool_value"),
    "integer": (2, "integer_value"),
    "double": (3, "double_value"),
    "string": (4, "string_value"),
    "integer_array": (7, "integer_array_value"),
    "double_array": (8, "double_array_value"),
    "string_array": (9, "string_array_value"),
}
"""``rcl_interfaces/ParameterType`` number and ``ParameterValue`` field of each type name."""


def _read(pv: Any) -> dict[str, Any]:
    for name, (number, field) in TYPES.items():
        if pv.type == number:
            value = getattr(pv, field)
            return {"type": name, "value": list(value) if number >= 7 else value}
    return {"type": f"type {pv.type}", "value": None}


def main(node_name: str, ops: list[Any]) -> int:
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    rclpy.init()
    node = rclpy.create_node("ppf_tma_param_calls")
    out: list[Any] = []
    try:
        getter = node.create_client(GetParameters, f"{node_name}/get_parameters")
        setter = node.create_client(SetParameters, f"{node_name}/set_parameters")
        deadline = time.monotonic() + TIMEOUT_S
        for client in (getter, setter):
            if not client.wait_for_service(max(0.0, deadline - time.monotonic())):
                print(f"RESULT {json.dumps(None)}", flush=True)
                return 1
        for op in ops:
            if op[0] == "get":
                future = getter.call_async(GetParameters.Request(names=op[1]))
                rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
                values = future.result().values if future.result() else []
                out.append({n: _read(v) for n, v in zip(op[1], values, strict=True)})
            else:
                _, name, type_name, value = op
                number, field = TYPES[type_name]
                pv = ParameterValue(type=number)
                setattr(pv, field, value)
                request = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
                future = setter.call_async(request)
                rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
                result = future.result().results[0] if future.result() else None
                out.append(
                    None
                    if result is None
                    else {"successful": result.successful, "reason": result.reason}
                )
        print("RESULT " + json.dumps(out), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], json.loads(sys.argv[2])))
