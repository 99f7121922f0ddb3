"""ament_python package xsarm_twist: builds with colcon in a ROS 2 workspace and installs with pip."""

from glob import glob

from setuptools import find_packages, setup

package_name = "xsarm_twist"


def share(folder: str, pattern: str = "*"):
    return (f"share/{package_name}/{folder}", sorted(glob(f"{folder}/{pattern}")))


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["tests", "tests.*", "bench", "bench.*", "tools", "compat", "compat.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        share("urdf", "*.urdf"),
        share("config", "*.yaml"),
        share("launch", "*.launch.py"),
        share("dances", "*.yaml"),
    ],
    install_requires=["setuptools", "numpy", "PyYAML"],
    python_requires=">=3.10",
    zip_safe=True,
    maintainer="xsarm_twist developers",
    maintainer_email="dev@example.com",
    description="PX100 Jacobian-vs-TF twist monitor, safe dance commander, simulator and analysis",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "xsarm-twist = xsarm_twist.cli:main",
            "twist_node = xsarm_twist.ros.monitor_node:main",
            "dance_node = xsarm_twist.ros.dance_node:main",
            "arm_sim_node = xsarm_twist.ros.arm_node:main",
            "state_publisher_node = xsarm_twist.ros.state_publisher:main",
            "supervisor_node = xsarm_twist.ros.supervisor_node:main",
        ],
    },
)
