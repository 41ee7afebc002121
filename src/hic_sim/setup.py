from setuptools import find_packages, setup

package_name = "hic_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hic maintainers",
    maintainer_email="maintainers@hic.example.org",
    description="The plant: simulator and disturbance nodes, dynamics, the offline closed loop",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "hic_sim = hic_sim.sim_node:main",
            "hic_disturbance = hic_sim.disturbance_node:main",
            "hic_franka_sim = hic_sim.franka_sim_node:main",
        ],
    },
)
