from setuptools import find_packages, setup

package_name = "hic_common"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["robots/*.urdf"]},  # the built-in robots' URDFs, beside model.py
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/urdf", ["hic_common/robots/planar4.urdf"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hic maintainers",
    maintainer_email="maintainers@hic.example.org",
    description="hic's shared parts: robot models, errors, parameter schemas, message helpers, node runner",
    license="Apache-2.0",
)
