from glob import glob

from setuptools import Extension, find_packages, setup

package_name = "hexa_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    # The steady ENABLED cycle in C (hexa_controller.supervisor is the reference). Optional: if
    # it does not build, the Python cycle runs. -ffp-contract=off: no fused multiply-add, so the
    # results match the Python ones bit for bit.
    ext_modules=[
        Extension(
            "hexa_controller._fastctl",
            ["hexa_controller/_fastctl.c"],
            depends=["hexa_controller/axis_loop.h"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-std=c99", "-Wall", "-Wextra"],
            optional=True,
        )
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="hexa maintainers",
    maintainer_email="hexa@example.com",
    description="Trajectory/setpoint controller of the hexa 6-DOF parallel mechanism.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["controller = hexa_controller.controller_node:main"]},
)
