"""Every third-party import of ppf_tma has its rosdep key in package.xml and its PyPI name in
setup.py, through the one mapping in ``ppf_tma/dependencies.py``.

The imports are read from the source (the AST of every module: top-level, function-local and
``TYPE_CHECKING`` imports alike), plus the ``pkg/msg/Name`` type names the code imports by
name at run time (``ros/dds.py``, ``ros/msgfill.py``).  ``setup.py``'s metadata is what
setuptools' ``egg_info`` writes from it here, not what the venv was installed with.
"""

from __future__ import annotations

import ast
import importlib.metadata
import importlib.util
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

import pytest
import yaml

from ppf_tma import dependencies
from ppf_tma.dependencies import BY_MODULE, ROS_DISTROS, RUNTIME, TEST, Dependency

ROOT = Path(__file__).resolve().parents[1]
TYPE_NAME = re.compile(r"^(?P<pkg>[a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z]\w*$")
OURS = {"ppf_tma", "helpers"} | {p.stem for p in (ROOT / "test" / "helpers").glob("*.py")}
"""The package and the tests' own helpers (test/helpers/; a helper run as a script imports its
siblings by their own names)."""
TYPESHED = {"_typeshed"}
"""The standard library's stub-only module (typeshed's, for type checkers: imported under
``TYPE_CHECKING``; ``sys.stdlib_module_names`` does not list it)."""


def third_party_imports(
    files: Iterable[Path], root: Path = ROOT, type_names: bool = True
) -> dict[str, set[str]]:
    """Top-level module -> the files that import it (or name one of its message types).

    :param files: Python sources.
    :param root: the files are named relative to it.
    :param type_names: count the packages of ``pkg/msg/Name`` string constants too.
    """
    found: dict[str, set[str]] = {}
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif type_names and isinstance(node, ast.Constant) and isinstance(node.value, str):
                match = TYPE_NAME.match(node.value)
                names = [match["pkg"]] if match else []
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in OURS | TYPESHED:
                    found.setdefault(top, set()).add(str(path.relative_to(root)))
    return found


def _package_xml() -> dict[str, set[str]]:
    root = ET.parse(ROOT / "package.xml").getroot()
    tags = ("depend", "exec_depend", "test_depend", "build_depend", "buildtool_depend")
    return {tag: {e.text.strip() for e in root.iter(tag) if e.text} for tag in tags}


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(line: str) -> str:
    return _normalise(re.split(r"[ ;<>=!~\[]", line.strip(), maxsplit=1)[0])


@pytest.fixture(scope="module")
def egg_info(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``*.egg-info`` directory setuptools writes from setup.py now."""
    out = tmp_path_factory.mktemp("egg")
    subprocess.run(
        [sys.executable, "setup.py", "-q", "egg_info", "--egg-base", str(out)],
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=120,
    )
    return next(out.glob("*.egg-info"))


@pytest.fixture(scope="module")
def setup_metadata(egg_info: Path) -> dict[str, set[str]]:
    """``install_requires`` and the extras as setuptools reads them from setup.py now."""
    requires = egg_info / "requires.txt"
    sections: dict[str, set[str]] = {"": set()}
    current = ""
    for line in requires.read_text().splitlines():
        if line.startswith("["):
            current = line.strip("[]")
            sections[current] = set()
        elif line.strip():
            sections[current].add(_requirement_name(line))
    return sections


def _missing(found: dict[str, set[str]], allowed: Iterable[Dependency]) -> list[str]:
    known = {d.module for d in allowed}
    return [f"{m} (in {', '.join(sorted(found[m]))})" for m in sorted(found) if m not in known]


def test_every_import_of_the_package_has_a_runtime_entry() -> None:
    found = third_party_imports(sorted((ROOT / "ppf_tma").rglob("*.py")))
    missing = _missing(found, RUNTIME)
    assert not missing, (
        "third-party modules without an entry in ppf_tma/dependencies.py RUNTIME "
        f"(add its rosdep key to package.xml too): {missing}"
    )
    # the walk sees what it must: function-local imports and by-name message types
    assert "distributed" in found and "ppf_tma/core/dask_executor.py" in found["distributed"]
    assert "ppf_tma/interface/topics.py" in found["rosgraph_msgs"]


def test_every_import_of_the_tests_has_an_entry() -> None:
    # imports only: the tests name made-up message types (acme_msgs/msg/...) on purpose
    found = third_party_imports(sorted((ROOT / "test").rglob("*.py")), type_names=False)
    missing = _missing(found, RUNTIME + TEST)
    assert not missing, f"test imports without an entry in ppf_tma/dependencies.py: {missing}"


def test_the_walk_catches_a_function_local_import(tmp_path: Path) -> None:
    source = tmp_path / "m.py"
    source.write_text(
        "import os\nfrom . import x\n\ndef f():\n    import requests.adapters\n"
        "    return 'foo_msgs/msg/Bar', 'not/a/type'\n"
    )
    found = third_party_imports([source], root=tmp_path)
    assert found == {"requests": {"m.py"}, "foo_msgs": {"m.py"}}
    assert _missing(found, RUNTIME) == ["foo_msgs (in m.py)", "requests (in m.py)"]


def test_package_xml_has_exactly_the_mapped_keys() -> None:
    xml = _package_xml()
    exec_keys = xml["exec_depend"] | xml["depend"]
    test_keys = xml["test_depend"] | xml["depend"]
    assert {d.rosdep for d in RUNTIME} - exec_keys == set(), "exec_depend missing in package.xml"
    assert {d.rosdep for d in TEST} - test_keys == set(), "test_depend missing in package.xml"
    mapped = {d.rosdep for d in RUNTIME + TEST}
    assert exec_keys | test_keys <= mapped, (
        f"package.xml keys without an entry in ppf_tma/dependencies.py: "
        f"{sorted((exec_keys | test_keys) - mapped)}"
    )


def test_setup_py_requires_every_pypi_name(setup_metadata: dict[str, set[str]]) -> None:
    runtime = {_normalise(d.pypi) for d in RUNTIME if d.pypi}
    assert runtime <= setup_metadata[""], sorted(runtime - setup_metadata[""])
    tests = {_normalise(d.pypi) for d in TEST if d.pypi}
    assert tests <= setup_metadata["test"], sorted(tests - setup_metadata["test"])
    ros = {d.module for d in RUNTIME if d.is_ros}
    assert not ros & setup_metadata[""], "ROS packages are not PyPI requirements"


@pytest.mark.distro
def test_each_entry_names_the_distribution_that_provides_its_module() -> None:
    provided = importlib.metadata.packages_distributions()
    ros_installed = importlib.util.find_spec("rclpy") is not None  # else: a checkout w/o ROS
    for dep in RUNTIME + TEST:
        if dep.is_ros and not ros_installed:
            continue
        assert importlib.util.find_spec(dep.module) is not None, f"{dep.module} not installed"
        if dep.pypi is not None:
            dists = {_normalise(d) for d in provided.get(dep.module, [])}
            # a meta-package (colcon-common-extensions) requires the one that has the module
            wanted = {_normalise(dep.pypi)} | {
                _requirement_name(r) for r in importlib.metadata.requires(dep.pypi) or []
            }
            assert wanted & dists, (dep, sorted(dists))


def _pins(path: Path) -> dict[str, str]:
    """The ``name==version`` lines of a requirements file: normalised name -> version."""
    pins = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[_normalise(name)] = version.strip()
    return pins


@pytest.mark.parametrize("distro", ROS_DISTROS)
def test_ros_wheels_of_each_distribution_are_pinned(distro: str) -> None:
    common = _pins(ROOT / "requirements.txt")
    ros = _pins(ROOT / f"requirements-{distro}.txt")
    assert all(name.startswith("ros-") for name in ros), "a distribution's file holds ROS only"
    assert not [name for name in common if name.startswith("ros-")], "requirements.txt: no ROS"
    wheels = {w for d in RUNTIME if (w := d.ros_wheel(distro)) is not None}
    assert len(wheels) == len([d for d in RUNTIME if d.is_ros]) - 1  # all but ppf_tma_msgs
    assert wheels <= ros.keys(), sorted(wheels - ros.keys())
    for wheel in wheels:  # the meta wheel pins its package at its own version
        package = "ros-" + wheel.removeprefix(f"ros-{distro}-")
        assert ros.get(package) == ros[wheel], (wheel, package)
    others = [n for n in ros for o in ROS_DISTROS if o != distro and n.startswith(f"ros-{o}-")]
    assert not others, f"{distro} pins another distribution's wheels: {others}"
    python = {_normalise(d.pypi) for d in RUNTIME + TEST if d.pypi}
    assert python <= common.keys() | {"stonesoup"}, sorted(python - common.keys())  # test pins


def test_the_makefile_builds_the_distributions_of_the_dependencies_module() -> None:
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    listed = re.search(r"^ROS_DISTROS := (.+)$", makefile, re.M)
    default = re.search(r"^DEFAULT_ROS_DISTRO := (\S+)$", makefile, re.M)
    assert listed and default
    assert tuple(listed[1].split()) == ROS_DISTROS
    assert default[1] == ROS_DISTROS[0]
    for distro in ROS_DISTROS:
        assert (ROOT / f"requirements-{distro}.txt").is_file(), distro


@pytest.mark.distro
def test_the_venv_holds_the_distribution_it_records() -> None:
    """``make setup`` writes the venv's distribution to ``<venv>/ros-distro``; every pin of
    that distribution's file is installed at its version, and no wheel of another one is."""
    if importlib.util.find_spec("rclpy") is None:
        pytest.skip("no ROS 2 wheels in this interpreter")
    record = Path(sys.prefix) / "ros-distro"
    assert record.is_file(), f"{record}: a venv of make setup records its distribution"
    distro = record.read_text(encoding="utf-8").strip()
    assert distro in ROS_DISTROS
    installed = {
        _normalise(d.metadata["Name"]): d.version for d in importlib.metadata.distributions()
    }
    for name, version in _pins(ROOT / f"requirements-{distro}.txt").items():
        assert installed.get(name) == version, (name, version, installed.get(name))
    prefixes = tuple(f"ros-{o}-" for o in ROS_DISTROS if o != distro)
    assert not [name for name in installed if name.startswith(prefixes)]


def test_keys_rosdistro_lacks_are_defined_in_our_rosdep_file() -> None:
    ours = yaml.safe_load((ROOT / "rosdep" / "ppf_tma.yaml").read_text())
    local = {d.rosdep for d in RUNTIME + TEST if not d.upstream}
    assert set(ours) == local  # and no upstream key is shadowed
    for key in local:
        assert {"debian", "ubuntu"} <= set(ours[key]), key
        (dep,) = [d for d in BY_MODULE.values() if d.rosdep == key]
        if key.endswith("-pip"):
            assert ours[key]["ubuntu"]["pip"]["packages"] == [dep.pypi], key


def test_dependencies_module_runs_on_its_own() -> None:
    """setup.py runs the module with runpy before anything is installed."""
    code = (
        "import runpy, sys; d = runpy.run_path(sys.argv[1]); "
        "assert not [m for m in sys.modules if m.startswith('ppf_tma')]; "
        "print(len(d['runtime_requirements']()))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, dependencies.__file__],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert int(proc.stdout) == len(dependencies.runtime_requirements())


def test_message_package_depends_on_every_package_its_messages_use() -> None:
    """``msg_defs/``: each ``pkg/Type`` field's package is a ``<depend>`` and a rosidl
    ``DEPENDENCIES`` entry (``ppf_tma_msgs`` itself aside)."""
    used = set()
    for msg in (ROOT / "msg_defs" / "msg").glob("*.msg"):
        for line in msg.read_text().splitlines():
            field = line.split("#", 1)[0].split()
            if field and "/" in field[0]:
                used.add(field[0].split("/")[0])
    assert used, "no nested message types found"
    root = ET.parse(ROOT / "msg_defs" / "package.xml").getroot()
    depends = {e.text.strip() for e in root.iter("depend") if e.text}
    cmake = (ROOT / "msg_defs" / "CMakeLists.txt").read_text()
    (listed,) = re.findall(r"DEPENDENCIES ([\w ]+)", cmake)
    assert used - {dependencies.MSGS_PACKAGE} <= depends, sorted(used - depends)
    assert used - {dependencies.MSGS_PACKAGE} <= set(listed.split()), listed


def test_license_file_is_the_license_every_manifest_names(egg_info: Path) -> None:
    """``LICENSE`` is the Apache License 2.0 that both package.xml files and setup.py name."""
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.split()[:4] == ["Apache", "License", "Version", "2.0,"]
    assert "END OF TERMS AND CONDITIONS" in text and "APPENDIX" in text  # the whole text
    for manifest in (ROOT / "package.xml", ROOT / "msg_defs" / "package.xml"):
        (license_tag,) = ET.parse(manifest).getroot().iter("license")
        assert (license_tag.text, license_tag.get("file")) == ("Apache-2.0", "LICENSE")
        assert (manifest.parent / "LICENSE").read_text(encoding="utf-8") == text, manifest
    pkg_info = (egg_info / "PKG-INFO").read_text(encoding="utf-8")
    assert re.search(r"^License(?:-Expression)?: Apache-2\.0$", pkg_info, re.M), pkg_info[:400]
    assert re.search(r"^License-File: LICENSE$", pkg_info, re.M), "setup.py ships no LICENSE"


def _marks(decorators: Iterable[ast.expr]) -> set[str]:
    """The ``pytest.mark.NAME`` names among *decorators* (or a ``pytestmark`` value)."""
    return {
        node.attr
        for decorator in decorators
        for node in ast.walk(decorator)
        if isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Attribute)
        and node.value.attr == "mark"
    }


def _ros_imports(node: ast.AST) -> list[str]:
    """The ROS modules (and ``ppf_tma.ros``, the rclpy layer) imported inside *node*."""
    ros = {d.module for d in RUNTIME if d.is_ros}
    found = []
    for sub in ast.walk(node):
        names = []
        if isinstance(sub, ast.Import):
            names = [alias.name for alias in sub.names]
        elif isinstance(sub, ast.ImportFrom) and sub.level == 0 and sub.module:
            names = [sub.module]
        found += [n for n in names if n.split(".")[0] in ros or n.startswith("ppf_tma.ros")]
    return found


def test_tests_that_use_the_ros_distribution_are_marked_for_the_second_one() -> None:
    """A test that imports ROS (or ``ppf_tma.ros``) is marked ``ros`` or ``distro``: CI runs
    those marks on the second distribution (``make test-ros``), the rest on the default."""
    wanted = {"ros", "distro"}
    unmarked = []
    for path in sorted((ROOT / "test").glob("test_*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        module_marks = _marks(
            n.value
            for n in tree.body
            if isinstance(n, ast.Assign)
            and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)
        )
        if module_marks & wanted:
            continue
        top = [n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]
        if any(_ros_imports(n) for n in top):
            unmarked.append(path.name)
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test"):
                if _ros_imports(node) and not _marks(node.decorator_list) & wanted:
                    unmarked.append(f"{path.name}::{node.name}")
    assert not unmarked, f"import ROS but are not marked ros or distro: {unmarked}"
