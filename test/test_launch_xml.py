"""The launch XML runner of ``ppf-tma launch``: every element, substitution, scope and error.

No ROS here: a package of the test's own (an ament prefix in a temporary directory with a
marker, an executable and launch files) stands in for an installed one, as in
``ament_index_python``'s layout.
"""

from __future__ import annotations

import os
import sys
import textwrap
from pathlib import Path

import pytest
import yaml  # type: ignore[import-untyped]

from ppf_tma.launch.interpreter import LaunchPlan, declared_args, describe
from ppf_tma.launch.node_action import NodeLaunch
from ppf_tma.launch.substitutions import Substitution, SubstitutionError, parse, substitute
from ppf_tma.launch.xml_tree import LaunchFileError

PKG = "demo_pkg"


@pytest.fixture
def prefix(tmp_path: Path) -> Path:
    """An ament prefix holding ``demo_pkg`` with the executables ``talker`` and ``listener``."""
    root = tmp_path / "install"
    (root / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (root / "share/ament_index/resource_index/packages" / PKG).write_text("")
    (root / "share" / PKG / "config").mkdir(parents=True)
    (root / "share" / PKG / "config/talker.yaml").write_text("/**:\n  ros__parameters: {}\n")
    lib = root / "lib" / PKG
    lib.mkdir(parents=True)
    for exe in ("talker", "listener"):
        (lib / exe).write_text(f"#!{sys.executable}\nimport sys\nprint(sys.argv)\n")
        (lib / exe).chmod(0o755)
    return root


@pytest.fixture
def env(prefix: Path) -> dict[str, str]:
    return {"AMENT_PREFIX_PATH": f"{prefix}{os.pathsep}/nonexistent", "HOME_DIR": "/home/x"}


def write(directory: Path, name: str, body: str) -> Path:
    path = directory / name
    path.write_text(textwrap.dedent(body).strip() + "\n")
    return path


def run(
    directory: Path, body: str, env: dict[str, str], **args: str
) -> tuple[LaunchPlan, list[list[str]]]:
    """Describe a launch file with *body*; also each node's command line."""
    plan = describe(write(directory, "test.launch.xml", body), args, env)
    return plan, [n.command(directory / "params") for n in plan.nodes]


def params_files(cmd: list[str]) -> list[dict[str, object]]:
    """The documents of the ``--params-file`` items of a command line."""
    return [
        yaml.safe_load(Path(cmd[i + 1]).read_text())
        for i, item in enumerate(cmd)
        if item == "--params-file"
    ]


# -- substitutions -----------------------------------------------------------------------------


class Scope:
    def __init__(self, configurations: dict[str, str], environment: dict[str, str]) -> None:
        self.configurations = configurations
        self.environment = environment


def test_substitution_syntax_follows_the_frontend_grammar() -> None:
    assert parse("plain text") == ["plain text"]
    assert parse("a $(var x) b") == ["a ", Substitution("var", (("x",),)), " b"]
    assert parse("$(var $(var inner))") == [
        Substitution("var", ((Substitution("var", (("inner",),)),),))
    ]
    assert parse("$(env NAME 'a b $(var x)')") == [
        Substitution("env", (("NAME",), ("a b ", Substitution("var", (("x",),)))))
    ]
    assert parse('$(env NAME "it\'s")') == [Substitution("env", (("NAME",), ("it's",)))]
    assert parse(r"cost \$(var x) and $ 5") == ["cost $(var x) and $ 5"]
    assert parse("$(var a)$(var b)") == [
        Substitution("var", (("a",),)),
        Substitution("var", (("b",),)),
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("$(var x", r"expected '\)' to close \$\(var at character 8"),
        ("$(var  x)", "expected an argument"),
        ("$( var x)", "expected a substitution name"),
        ("$(env 'x)", "unterminated ' quote"),
        ("$(eval 1 + 2)", r"substitution \$\(eval\) is not supported by ppf-tma launch"),
        ("a $(var $(command ls))", r"\$\(command\) is not supported"),
    ],
)
def test_bad_substitutions_are_named(text: str, message: str) -> None:
    with pytest.raises(SubstitutionError, match=message):
        parse(text)


def test_substitutions_are_performed_like_launch_does(prefix: Path) -> None:
    scope = Scope(
        {"x": "1", "name": "x"},
        {"HOME_DIR": "/home/x", "AMENT_PREFIX_PATH": str(prefix)},
    )
    assert substitute("v$(var x)", scope) == "v1"
    assert substitute("$(var $(var name))", scope) == "1"
    assert substitute("$(var missing fallback)", scope) == "fallback"
    assert substitute("$(var x $(env UNSET_VARIABLE))", scope) == "1"  # the default is lazy
    assert substitute("$(env HOME_DIR)/a", scope) == "/home/x/a"
    assert substitute("$(env UNSET_VARIABLE 'the default')", scope) == "the default"
    assert substitute(f"$(find-pkg-share {PKG})/config", scope) == f"{prefix}/share/{PKG}/config"
    with pytest.raises(SubstitutionError, match="launch configuration 'missing' does not exist"):
        substitute("$(var missing)", scope)
    with pytest.raises(SubstitutionError, match="environment variable 'UNSET_VARIABLE' does not"):
        substitute("$(env UNSET_VARIABLE)", scope)
    with pytest.raises(SubstitutionError, match="package 'nope' not found in the ament index"):
        substitute("$(find-pkg-share nope)", scope)
    with pytest.raises(SubstitutionError, match=r"\$\(var\) expects 1 or 2 argument\(s\), got 3"):
        substitute("$(var a b c)", scope)


# -- arg, let, group, push-ros-namespace -------------------------------------------------------


def test_args_take_the_command_line_then_their_default(
    tmp_path: Path, env: dict[str, str]
) -> None:
    body = """
        <launch>
          <arg name="a" default="one" description="first"/>
          <arg name="b" default="$(var a)-two"/>
          <let name="c" value="$(var b)!"/>
        </launch>
    """
    plan, _ = run(tmp_path, body, env)
    assert {k: plan.configurations[k] for k in "abc"} == {
        "a": "one",
        "b": "one-two",
        "c": "one-two!",
    }
    plan, _ = run(tmp_path, body, env, a="uno")
    assert plan.configurations["b"] == "uno-two"
    assert [(a.name, a.default, a.description) for a in plan.args] == [
        ("a", "one", "first"),
        ("b", "$(var a)-two", ""),
    ]


def test_a_required_arg_not_given_is_an_error_naming_it(
    tmp_path: Path, env: dict[str, str]
) -> None:
    body = '<launch>\n  <arg name="robot" description="which robot"/>\n</launch>'
    with pytest.raises(
        LaunchFileError,
        match=r"test.launch.xml:2: <arg>: required launch argu"
        r"ment 'robot' \(description: 'which robot'\) was not provided: give "
        r"it as robot:=VALUE",
    ):
        run(tmp_path, body, env)
    plan, _ = run(tmp_path, body, env, robot="r2")
    assert plan.configurations["robot"] == "r2"
    assert [a.name for a in declared_args(tmp_path / "test.launch.xml", env)] == ["robot"]


def test_an_undeclared_command_line_argument_is_an_error(
    tmp_path: Path, env: dict[str, str]
) -> None:
    with pytest.raises(LaunchFileError, match=r"launch argument\(s\) filtr not declared by"):
        run(tmp_path, '<launch><arg name="filter" default="x"/></launch>', env, filtr="y")


def test_groups_scope_configurations_and_the_namespace(
    tmp_path: Path, env: dict[str, str]
) -> None:
    body = f"""
        <launch>
          <let name="v" value="outer"/>
          <group>
            <let name="v" value="inner"/>
            <push-ros-namespace namespace="a"/>
            <push_ros_namespace namespace="b"/>
            <node pkg="{PKG}" exec="talker" name="n1" namespace="c"/>
            <node pkg="{PKG}" exec="talker" name="n2" namespace="/abs"/>
            <node pkg="{PKG}" exec="talker" name="n3"/>
          </group>
          <node pkg="{PKG}" exec="talker" name="n4"/>
          <group scoped="false">
            <push-ros-namespace namespace="leaks"/>
            <let name="v" value="leaked"/>
          </group>
          <node pkg="{PKG}" exec="talker" name="n5"/>
          <group>
            <push-ros-namespace namespace=""/>
            <node pkg="{PKG}" exec="listener" name="n6"/>
          </group>
        </launch>
    """
    plan, _ = run(tmp_path, body, env)
    assert [n.namespace for n in plan.nodes] == [
        "/a/b/c",
        "/abs",
        "/a/b",
        None,
        "/leaks",
        "/leaks",
    ]
    assert plan.configurations["v"] == "leaked"
    assert plan.configurations["ros_namespace"] == "/leaks"


def test_push_ros_namespace_of_an_invalid_name_is_an_error(
    tmp_path: Path, env: dict[str, str]
) -> None:
    body = '<launch>\n<group>\n<push-ros-namespace namespace="9lives"/>\n</group>\n</launch>'
    with pytest.raises(
        LaunchFileError,
        match=r":3: <push-ros-namespace>: the resulting name"
        r"space '/9lives' is invalid \(token '9lives'",
    ):
        run(tmp_path, body, env)


# -- node ------------------------------------------------------------------------------------


def test_node_command_line_is_what_launch_ros_builds(
    tmp_path: Path, env: dict[str, str], prefix: Path
) -> None:
    write(tmp_path, "extra.yaml", "/**:\n  ros__parameters:\n    rate: 2.0\n")
    body = f"""
        <launch>
          <arg name="filter" default="ppf"/>
          <group>
            <push-ros-namespace namespace="/ns"/>
            <node pkg="{PKG}" exec="talker" name="tk" output="screen">
              <param from="$(find-pkg-share {PKG})/config/talker.yaml"/>
              <param name="filter" value="$(var filter)"/>
              <param name="count" value="5000"/>
              <param name="ratio" value="0.05"/>
              <param name="flag" value="true"/>
              <param name="ids" value="[a, b]"/>
              <param name="empty" value=""/>
              <param name="text" value="a: b: c"/>
              <param from="{tmp_path}/extra.yaml"/>
              <remap from="bearing" to="/sonar/bearing"/>
              <remap from="odom" to="$(var filter)/odom"/>
            </node>
          </group>
          <node pkg="{PKG}" exec="listener">
            <param name="x" value="1"/>
          </node>
        </launch>
    """
    plan, (talker, listener) = run(tmp_path, body, env, filter="ekf")
    exe = str(prefix / "lib" / PKG / "talker")
    files = [talker[i + 1] for i, item in enumerate(talker) if item == "--params-file"]
    assert talker == [
        exe, "--ros-args", "-r", "__node:=tk", "-r", "__ns:=/ns",
        "--params-file", str(prefix / "share" / PKG / "config/talker.yaml"),
        *[item for f in files[1:8] for item in ("--params-file", f)],
        "--params-file", str(tmp_path / "extra.yaml"),
        "-r", "bearing:=/sonar/bearing", "-r", "odom:=ekf/odom",
    ]  # fmt: skip
    documents = params_files(talker)[1:8]
    assert documents == [
        {"/ns/tk": {"ros__parameters": {"filter": "ekf"}}},
        {"/ns/tk": {"ros__parameters": {"count": 5000}}},
        {"/ns/tk": {"ros__parameters": {"ratio": 0.05}}},
        {"/ns/tk": {"ros__parameters": {"flag": True}}},
        {"/ns/tk": {"ros__parameters": {"ids": ["a", "b"]}}},
        {"/ns/tk": {"ros__parameters": {"empty": ""}}},
        {"/ns/tk": {"ros__parameters": {"text": "a: b: c"}}},  # not YAML: a string
    ]
    # No name, no namespace: no __node / __ns, and the parameters' key is the wildcard.
    assert listener[:2] == [str(prefix / "lib" / PKG / "listener"), "--ros-args"]
    assert "-r" not in listener
    assert params_files(listener) == [{"/**": {"ros__parameters": {"x": 1}}}]
    node = plan.nodes[0]
    assert isinstance(node, NodeLaunch) and node.output == "screen" and node.full_name == "/ns/tk"
    assert plan.nodes[1].output == "log"  # launch's default
    assert not node.respawn and node.ros_args == ()


def test_ros_args_come_first_and_respawn_takes_substitutions(
    tmp_path: Path, env: dict[str, str], prefix: Path
) -> None:
    """``ros_args`` is a ``--ros-args`` section of its own before launch_ros's (``Node(
    ros_arguments=...)``); ``respawn`` and its delay take substitutions (launch arguments)."""
    body = f"""
        <launch>
          <arg name="log_level" default="info"/>
          <arg name="respawn" default="false"/>
          <node pkg="{PKG}" exec="talker" name="tk" ros_args="--log-level $(var log_level)"
                respawn="$(var respawn)" respawn_delay="2.5" respawn_max_retries="3"/>
        </launch>
    """
    plan, (talker,) = run(tmp_path, body, env, log_level="debug", respawn="true")
    exe = str(prefix / "lib" / PKG / "talker")
    assert talker == [exe, "--ros-args", "--log-level", "debug", "--ros-args", "-r", "__node:=tk"]
    (node,) = plan.nodes
    assert (node.respawn, node.respawn_delay, node.respawn_max_retries) == (True, 2.5, 3)
    plan, _ = run(tmp_path, body, env)
    assert not plan.nodes[0].respawn


@pytest.mark.parametrize(
    ("node", "message"),
    [
        (f'<node pkg="{PKG}" exec="nope"/>', "executable 'nope' not found in package 'demo_pkg'"),
        ('<node pkg="other" exec="talker"/>', "package 'other' not found in the ament index"),
        (f'<node pkg="{PKG}"/>', "missing attribute 'exec'"),
        (f'<node pkg="{PKG}" exec="talker" launch-prefix="gdb"/>', "'launch-prefix' is not sup"),
        (f'<node pkg="{PKG}" exec="talker" respawn="yes"/>', "respawn must be true or false"),
        (f'<node pkg="{PKG}" exec="talker" respawn_delay="-1"/>', "finite number >= 0"),
        (f'<node pkg="{PKG}" exec="talker" respawn_max_retries="2.5"/>', "must be an integer"),
        (f'<node pkg="{PKG}" exec="talker" ros_args="--log-level \'x"/>', "ros_args"),
        (f'<node pkg="{PKG}" exec="talker" name="a-b"/>', "name 'a-b': a node name holds"),
        (f'<node pkg="{PKG}" exec="talker" namespace="/a//b"/>', "must not contain '//'"),
        (f'<node pkg="{PKG}" exec="talker" output="own_log"/>', "output 'own_log'"),
        (
            f'<node pkg="{PKG}" exec="talker"><env name="A" value="1"/></node>',
            "supported inside <node>",
        ),
        (f'<node pkg="{PKG}" exec="talker"><param name="a"/></node>', "needs a 'value'"),
        (f'<node pkg="{PKG}" exec="talker"><param value="1"/></node>', "needs 'name' and 'va"),
        (f'<node pkg="{PKG}" exec="talker"><param name="a" from="f"/></node>', "mutually excl"),
        (f'<node pkg="{PKG}" exec="talker"><param from="/no/such.yaml"/></node>', "params file"),
        (f'<node pkg="{PKG}" exec="talker"><param name="a" value="{{x: 1}}"/></node>', "a dict"),
        (f'<node pkg="{PKG}" exec="talker"><param name="a" value="[1, x]"/></node>', "one type"),
        (
            '<node pkg="demo_pkg" exec="talker"><param name="a" value="$(var x): :"/></node>',
            "YAML",
        ),
        (f'<node pkg="{PKG}" exec="talker"><remap from="a"/></node>', "missing attribute 'to'"),
    ],
)
def test_node_errors_name_the_element_and_the_line(
    tmp_path: Path, env: dict[str, str], node: str, message: str
) -> None:
    with pytest.raises(LaunchFileError, match=r"test.launch.xml:3: <\w+>: .*" + message) as caught:
        run(tmp_path, f"<launch>\n<arg name='x' default='1'/>\n{node}\n</launch>", env)
    assert str(caught.value).count("test.launch.xml") == 1, caught.value


# -- include ---------------------------------------------------------------------------------


def test_include_sets_its_args_in_the_current_scope(tmp_path: Path, env: dict[str, str]) -> None:
    write(
        tmp_path,
        "child.launch.xml",
        f"""
        <launch>
          <arg name="who" default="child_default"/>
          <arg name="level" default="0"/>
          <let name="set_by_child" value="$(var who)"/>
          <node pkg="{PKG}" exec="talker" name="$(var who)"/>
        </launch>
        """,
    )
    body = f"""
        <launch>
          <let name="level" value="from-parent"/>
          <group>
            <include file="{tmp_path}/child.launch.xml"><arg name="who" value="a"/></include>
          </group>
          <include file="{tmp_path}/child.launch.xml"/>
        </launch>
    """
    plan, _ = run(tmp_path, body, env)
    assert [n.name for n in plan.nodes] == ["a", "child_default"]
    # Not scoped: the second include's configurations stay; the parent's reach the child.
    assert plan.configurations["set_by_child"] == "child_default"
    assert plan.configurations["level"] == "from-parent"
    assert [a.name for a in plan.args] == ["who", "level", "who", "level"]


def test_include_errors(tmp_path: Path, env: dict[str, str]) -> None:
    write(tmp_path, "needs.launch.xml", '<launch><arg name="robot"/></launch>')
    write(
        tmp_path,
        "loop.launch.xml",
        f'<launch><include file="{tmp_path}/loop.launch.xml"/></launch>',
    )
    with pytest.raises(LaunchFileError, match="misses required argument 'robot'"):
        run(tmp_path, f'<launch><include file="{tmp_path}/needs.launch.xml"/></launch>', env)
    with pytest.raises(LaunchFileError, match="launch file includes itself"):
        run(tmp_path, f'<launch><include file="{tmp_path}/loop.launch.xml"/></launch>', env)
    with pytest.raises(LaunchFileError, match="does not exist"):
        run(tmp_path, f'<launch><include file="{tmp_path}/no.launch.xml"/></launch>', env)
    with pytest.raises(LaunchFileError, match="includes XML launch files only"):
        run(tmp_path, '<launch><include file="x.launch.py"/></launch>', env)


# -- what is outside the subset, malformed files ----------------------------------------------


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("<launch>\n  <executable cmd='ls'/>\n</launch>", r":2: <executable>: not supported"),
        ("<launch>\n<set_parameter name='a' value='1'/>\n</launch>", r":2: <set_parameter>: not"),
        ("<launch>\n<group>\n<timer period='1'/>\n</group>\n</launch>", r":3: <timer>: not sup"),
        ("<launch>\n<arg name='a' default='1'><choice value='1'/></arg>\n</launch>", "<choice>"),
        ("<launch>\n<arg name='a' if='true' default='1'/>\n</launch>", "attribute 'if' is not"),
        ("<launch>\n<group scoped='maybe'/>\n</launch>", "scoped must be true or false"),
        ("<launch version='0.1.1'>\n</launch>", r":1: <launch>: attribute 'version'"),
        ("<robot/>", r":1: <robot>: the root element of a launch file must be <launch>"),
        ("<launch>\n<arg name='a'>\n</launch>", r":3: malformed XML: mismatched tag"),
        ("<launch><let name='a' value='$(eval 1)'/></launch>", r"<let>: value: substitution"),
        (
            f"<launch><node pkg='{PKG}' exec='talker'><param name='a' value='$(eval 1)'/></node>"
            "</launch>",
            r":1: <param>: value: substitution \$\(eval\) is not supported",
        ),
    ],
)
def test_anything_outside_the_subset_is_a_clear_error(
    tmp_path: Path, env: dict[str, str], body: str, message: str
) -> None:
    with pytest.raises(LaunchFileError, match=message) as caught:
        run(tmp_path, body, env)
    assert str(caught.value).count("test.launch.xml") == 1, caught.value  # said once
