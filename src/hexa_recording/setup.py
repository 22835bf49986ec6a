from setuptools import find_packages, setup

package_name = "hexa_recording"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hexa maintainers",
    maintainer_email="hexa@example.com",
    description="Recording and replay for hexa: the MCAP writer, the topic recorder, CAN frame "
    "recording, bag recovery and replay",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "recorder = hexa_recording.recorder_node:main",
            "replay = hexa_recording.replay_node:main",
            "recover = hexa_recording.bag_recover:main",
        ],
    },
)
