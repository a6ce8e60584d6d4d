"""The structure rules: layers import downwards only, declared dependencies match the imports,
every console script works, one set of defaults, one version."""
import ast
import os
import re
import subprocess
import sys
from importlib.metadata import distribution
from pathlib import Path

import pytest

REPO = Path(__file__).parents[1]
SRC = REPO / "ros_ws" / "src"

#: Layer of every first-party package (docs/architecture.md); a module may import only from
#: its own layer's package and the layers below.
LAYERS = {
    "cupball_core": 0, "analysis": 1, "cupball_ros": 1,
    "cupball_plant": 2, "cupball_sensor": 2, "estimator": 2, "ofc_controller": 2, "input_shaping": 2,
    "cupball_bringup": 3, "cupball_experiments": 4,
}
#: Who may import whom, beyond "a lower layer": analysis needs only the core; the stage
#: packages do not import one another; ROS-free packages import no ROS.
ALLOWED = {
    "cupball_core": set(),
    "analysis": {"cupball_core"},
    "cupball_ros": {"cupball_core"},
    **{p: {"cupball_core", "cupball_ros"} for p in ("cupball_plant", "cupball_sensor", "estimator", "ofc_controller", "input_shaping")},
    "cupball_bringup": {"cupball_core", "cupball_ros"},
    "cupball_experiments": {"cupball_core", "cupball_bringup", "analysis"},
}
ROS_MODULES = {"rclpy", "rcl_interfaces", "sensor_msgs", "rosgraph_msgs", "std_msgs", "builtin_interfaces"}
ROS_FREE = {"cupball_core", "analysis"}
#: Modules of the stage packages that are numerics (no ROS) although their package has a node.
NUMERICS = ["cupball_plant/dynamics.py", "cupball_sensor/sensing.py", "estimator/kalman.py",
            "ofc_controller/policy.py", "cupball_plant/nonlinear.py", "cupball_plant/perturbation.py",
            "input_shaping/shaper.py", "cupball_bringup/replay.py", "cupball_experiments/batch.py",
            "cupball_experiments/evaluate.py"]


def package_dir(pkg: str) -> Path:
    return REPO / "analysis" if pkg == "analysis" else SRC / pkg / pkg


def imports_of(path: Path) -> set[str]:
    """Top-level names of every absolute import in a module (also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def violations(pkg: str, files) -> list[str]:
    bad = []
    for f in files:
        used = imports_of(f)
        for other in used & set(LAYERS) - {pkg}:
            if other not in ALLOWED[pkg]:
                bad.append(f"{f.relative_to(REPO)} imports {other}")
        if pkg in ROS_FREE and used & ROS_MODULES:
            bad.append(f"{f.relative_to(REPO)} imports ROS ({sorted(used & ROS_MODULES)})")
    return bad


@pytest.mark.parametrize("pkg", sorted(LAYERS))
def test_imports_point_down_the_layers(pkg):
    assert not violations(pkg, sorted(package_dir(pkg).rglob("*.py")))


def test_numerics_modules_import_no_ros():
    bad = [m for m in NUMERICS if imports_of(SRC / m.split("/")[0] / m) & ROS_MODULES]
    assert not bad


def test_the_layer_check_catches_an_upward_import(tmp_path):
    """The rule has teeth: an analysis module importing bringup, a core module importing ROS."""
    upward = _inside_repo("bad_upward.py", "from cupball_bringup.launch import run_graph\n")
    assert violations("analysis", [upward]) == [f"{upward.relative_to(REPO)} imports cupball_bringup"]
    ros = _inside_repo("bad_ros.py", "def f():\n    import rclpy\n")
    assert len(violations("cupball_core", [ros])) == 1


def _inside_repo(name: str, text: str) -> Path:
    """A scratch module inside the repo's tree (violations() names paths relative to it)."""
    target = REPO / ".pytest_cache" / name
    target.parent.mkdir(exist_ok=True)
    target.write_text(text)
    return target


def declared(pkg: str) -> set[str]:
    xml = (SRC / pkg / "package.xml").read_text()
    return set(re.findall(r"<exec_depend>(\w+)</exec_depend>", xml))


@pytest.mark.parametrize("pkg", sorted(set(LAYERS) - {"analysis"}))
def test_package_xml_and_setup_py_declare_the_workspace_imports(pkg):
    used = set().union(*(imports_of(f) for f in package_dir(pkg).rglob("*.py"))) & set(LAYERS) - {pkg, "analysis"}
    assert used <= declared(pkg), f"{pkg}/package.xml lacks {sorted(used - declared(pkg))}"
    requires = {r.split()[0] for r in (distribution(pkg).requires or [])}
    assert used <= requires, f"{pkg}/setup.py install_requires lacks {sorted(used - requires)}"
    if used & ROS_MODULES - {"rclpy"}:
        assert used & ROS_MODULES <= declared(pkg) | {"rcl_interfaces"}


CONSOLE_SCRIPTS = sorted({(ep.name, ep.value, dist) for dist in LAYERS for ep in
                          distribution("cupball-analysis" if dist == "analysis" else dist).entry_points
                          if ep.group == "console_scripts"})


def test_every_package_has_console_scripts():
    assert {d for _, _, d in CONSOLE_SCRIPTS} == set(LAYERS)


@pytest.mark.parametrize("name,target,dist", CONSOLE_SCRIPTS, ids=[c[0] for c in CONSOLE_SCRIPTS])
def test_console_script_imports_and_answers_help(name, target, dist):
    """Each console_scripts target imports (importlib.metadata) and ``--help`` exits 0."""
    module, func = target.split(":")
    code = f"import sys; from {module} import {func} as main; sys.argv = [{name!r}, '--help']; sys.exit(main())"
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "102"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage" in r.stdout.lower() or "--ros-args" in r.stdout or "ros2 run" in r.stdout, r.stdout[:500]


def test_dataclass_defaults_are_the_shipped_yaml():
    """One source of defaults: Config() equals the shipped cupball.yaml in every parameter."""
    from cupball_core.config import Config, load_config

    shipped, defaults = load_config().to_flat(), Config().to_flat()
    assert shipped.keys() == defaults.keys()
    differ = {k: (defaults[k], shipped[k]) for k in shipped if defaults[k] != shipped[k]}
    assert not differ


def test_one_version_everywhere():
    from cupball_core import __version__

    found = {"pyproject.toml": re.search(r'^version = "(.+)"', (REPO / "pyproject.toml").read_text(), re.M)[1]}
    for pkg in set(LAYERS) - {"analysis"}:
        found[f"{pkg}/package.xml"] = re.search(r"<version>(.+)</version>", (SRC / pkg / "package.xml").read_text())[1]
        found[f"{pkg}/setup.py"] = re.search(r'version="(.+)"', (SRC / pkg / "setup.py").read_text())[1]
    assert {k: v for k, v in found.items() if v != __version__} == {}


def test_a_node_process_starts_without_scipy_numba_or_matplotlib():
    """What a node process imports before its node exists (``cupball_ros.host`` and the node
    classes the launcher starts): no scipy, numba or matplotlib. Their imports cost 0.2-0.7 s
    of CPU each here, and a run starts six node processes at once on two cores."""
    from cupball_bringup.launch import CONTROLLER_NODES, NODES, POLICY_NODE

    modules = ["cupball_ros.host", *(v.split(":")[0] for v in [*NODES.values(), *CONTROLLER_NODES.values(), POLICY_NODE])]
    code = (f"import sys\nfor m in {modules!r}:\n    __import__(m)\n"
            "print(sorted(m for m in ('scipy', 'numba', 'matplotlib') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
