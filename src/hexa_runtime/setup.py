from setuptools import find_packages, setup

package_name = "hexa_runtime"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["fastdds_loopback.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="hexa maintainers",
    maintainer_email="hexa@example.com",
    description="What every hexa process shares (real time, node main, DDS, YAML, CDR, names)",
    license="Apache-2.0",
    tests_require=["pytest"],
)
