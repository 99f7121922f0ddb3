"""The embedded tf2_ros is a distribution of its own, and never in the way of a real one.

A sourced ROS 2 workspace puts its tf2_ros on PYTHONPATH, which comes before the venv's
site-packages: these tests stand a package named tf2_ros there and check that it is the one
imported, and that the installer then leaves the venv alone.
"""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import tf2_py
import tf2_ros

ROOT = Path(__file__).resolve().parents[2]
COMPAT = ROOT / "compat"


def stand_in(tmp_path: Path) -> Path:
    """A directory holding a package named tf2_ros (and tf2_py), as a ROS 2 install space would."""
    site = tmp_path / "ros_install" / "lib" / "python3" / "site-packages"
    for name in ("tf2_ros", "tf2_py"):
        pkg = site / name
        pkg.mkdir(parents=True)
        (pkg / "__init__.py").write_text(f"WHO = 'stand-in {name}'\n")
    (site / "tf2_ros" / "buffer.py").write_text("class Buffer:\n    pass\n")
    (site / "tf2_ros" / "transform_listener.py").write_text("class TransformListener:\n    pass\n")
    return site


def run(code: str, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return subprocess.run([sys.executable, "-c", code], env=env, cwd="/", capture_output=True, text=True,
                          timeout=60)


def test_the_venv_imports_the_embedded_package_by_default():
    assert tf2_ros.__embedded_in__ == "xsarm_twist"
    assert tf2_py.__embedded_in__ == "xsarm_twist"
    assert Path(tf2_ros.__file__).resolve().is_relative_to(Path(sys.prefix).resolve())


def test_a_tf2_ros_earlier_on_the_path_is_the_one_imported(tmp_path):
    site = stand_in(tmp_path)
    out = run("import tf2_ros, tf2_py, tf2_ros.buffer; print(tf2_ros.WHO, '|', tf2_py.WHO, '|', tf2_ros.__file__)",
              site)
    assert out.returncode == 0, out.stderr
    who_ros, who_py, where = (part.strip() for part in out.stdout.split("|"))
    assert (who_ros, who_py) == ("stand-in tf2_ros", "stand-in tf2_py")
    assert Path(where).is_relative_to(site)


def test_the_installer_leaves_a_real_tf2_ros_alone(tmp_path):
    site = stand_in(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(site))
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "install_tf2_ros.py")], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "a real tf2_ros is importable" in out.stdout and "nothing installed" in out.stdout
    assert str(site) in out.stdout


def test_a_distribution_of_its_own_that_colcon_and_the_main_package_ignore():
    dist = importlib.metadata.distribution("xsarm-twist-tf2-ros")
    files = {str(f) for f in dist.files}
    assert {"tf2_ros/__init__.py", "tf2_ros/buffer.py", "tf2_py/__init__.py"} <= files
    assert (COMPAT / "COLCON_IGNORE").is_file()
    # the main package's setup.py finds neither tf2_ros nor tf2_py
    out = run(
        f"import os, setuptools, distutils.core as d; os.chdir({str(ROOT)!r}); "
        "dist = d.run_setup('setup.py', stop_after='init'); print(' '.join(dist.packages))")
    assert out.returncode == 0, out.stderr
    packages = out.stdout.split()
    assert "xsarm_twist" in packages
    assert not [p for p in packages if p.startswith(("tf2", "compat"))]
    own = importlib.metadata.distribution("xsarm_twist").files or []
    assert not [f for f in own if str(f).startswith(("tf2_ros", "tf2_py"))]


def test_importing_tf2_py_loads_what_the_real_bindings_load():
    # the real extension imports rclpy.time and the message modules when it loads; code written against
    # it (tf2_py's own tests, say) may use rclpy.time after only "import rclpy"
    out = run("import rclpy, tf2_py; print(rclpy.time.Time(seconds=1).nanoseconds)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1000000000"
