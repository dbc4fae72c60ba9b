from setuptools import find_packages, setup

package_name = "locoman_validator"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="locoman developers",
    maintainer_email="locoman@example.org",
    description="Dynamic simulation and constraint checks of locoman plans.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "validator = locoman_validator.node:main",
        ],
    },
)
