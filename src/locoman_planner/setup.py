from setuptools import find_packages, setup

package_name = "locoman_planner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # The HTML report's template, script and style, read beside report/html.py.
    package_data={package_name: ["report/assets/*.html", "report/assets/*.js", "report/assets/*.css"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="locoman developers",
    maintainer_email="locoman@example.org",
    description="Contact and path planning for relocatable space robots.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "contact_planner = locoman_planner.ros.contact_planner_node:main",
            "path_planner = locoman_planner.ros.path_planner_node:main",
            "executor = locoman_planner.ros.executor_node:main",
            "locoman = locoman_planner.ros.cli:main",
            "mock_controller = locoman_planner.ros.mock_robot:controller_main",
            "mock_si_driver = locoman_planner.ros.mock_robot:si_driver_main",
        ],
    },
)
