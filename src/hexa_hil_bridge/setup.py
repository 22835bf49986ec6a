from glob import glob

from setuptools import Extension, find_packages, setup

package_name = "hexa_hil_bridge"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/protocol", ["protocol/hexa.dbc"]),
        ("share/" + package_name + "/firmware_c", glob("firmware_c/*")),
    ],
    # The feedback path in C (hexa_hil_bridge.feedback is the reference). Optional: if it does
    # not build, the Python class runs. -ffp-contract=off: no fused multiply-add, so the results
    # match the Python ones bit for bit.
    ext_modules=[
        Extension(
            "hexa_hil_bridge._fastbridge",
            ["hexa_hil_bridge/_fastbridge.c"],
            extra_compile_args=["-O2", "-ffp-contract=off", "-std=c99", "-Wall", "-Wextra"],
            optional=True,
        )
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="hexa maintainers",
    maintainer_email="hexa@example.com",
    description="Hardware-in-the-loop bridge (CAN) of the hexa 6-DOF parallel mechanism.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "target_sim = hexa_hil_bridge.target_sim:main",
            "can_tap = hexa_hil_bridge.can_tap:main",
            "hil_bridge = hexa_hil_bridge.hil_bridge_node:main",
            # moved to hexa_recording (ros2 run hexa_recording ...); the old names keep working
            "recorder = hexa_recording.recorder_node:main",
            "replay = hexa_recording.replay_node:main",
            "recover = hexa_recording.bag_recover:main",
        ],
        # python-can's documented way to add interfaces: can.Bus(interface="hexa_ipc") works in
        # any program once the package is installed, without importing it first
        "can.interface": [
            "hexa_ipc = hexa_hil_bridge.ipc_bus:IpcBus",
            "hexa_virtual = hexa_hil_bridge.fast_virtual:FastVirtualBus",
        ],
    },
)
