from glob import glob

from setuptools import find_packages, setup

package_name = "hexa_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hexa maintainers",
    maintainer_email="hexa@example.com",
    description="Bring-up of the hexa suite: all-in-one runner, demo scenario, launch files.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "all_in_one = hexa_bringup.all_in_one:main",
            "demo = hexa_bringup.demo:main",
            "regress = hexa_bringup.regress:main",
            "lockstep = hexa_bringup.lockstep:main",
        ]
    },
)
