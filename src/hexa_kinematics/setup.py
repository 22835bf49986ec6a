from glob import glob

from setuptools import Extension, find_packages, setup

try:  # cffi builds the compiled inverse dynamics; without it the pure-Python reference runs
    import cffi  # noqa: F401

    CFFI_MODULES = ["hexa_kinematics/dynamics/build_cdyn.py:ffibuilder"]
except ImportError:
    CFFI_MODULES = []

package_name = "hexa_kinematics"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    # Compiled fast path of inverse()/forward(). Optional: if it does not build, the pure-Python
    # code (the reference implementation) is used. -ffp-contract=off: no fused multiply-add, so
    # the C results match the Python ones to the last bits on every architecture. -O3
    # -fno-math-errno -fno-trapping-math: the batch loop vectorises (neither changes a result).
    ext_modules=[
        Extension(
            "hexa_kinematics._fastkin",
            ["hexa_kinematics/_fastkin.c"],
            depends=["hexa_kinematics/fastkin_ik.h"],
            extra_compile_args=[
                "-O3",
                "-fno-math-errno",
                "-fno-trapping-math",
                "-ffp-contract=off",
                "-std=c99",
            ],
            optional=True,
        )
    ],
    cffi_modules=CFFI_MODULES,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="hexa maintainers",
    maintainer_email="hexa@example.com",
    description="Kinematics of the hexa 6-DOF parallel mechanism",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "ik_service = hexa_kinematics.ik_service_node:main",
            "workspace = hexa_kinematics.workspace:main",
        ],
    },
)
