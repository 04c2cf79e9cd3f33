# SPDX-License-Identifier: Apache-2.0
"""Sphinx settings of the manual; rosdoc2 wraps them (``make docs``, as index.ros.org builds).

rosdoc2 adds the project's name, version and authors from package.xml, autodoc and the
sphinx-apidoc pages of the package. What is set here: Markdown pages (MyST), nitpicky
cross-references, nothing fetched from the network (no intersphinx), and the API reference
limited to ``core/`` (the ROS-free algorithms); the nodes are documented by their pages.
"""
extensions = ["myst_parser", "sphinx.ext.napoleon"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_heading_anchors = 3
nitpicky = True
html_theme = "sphinx_rtd_theme"
html_static_path = ["_static"]
html_css_files = ["wrap-tables.css"]     # tables fit the column (test/docs_check.py)
rosdoc2_settings = {
    "enable_intersphinx": False,
    "automatically_extend_intersphinx_mapping": False,
}
napoleon_google_docstring = False
autodoc_member_order = "bysource"
# sphinx-apidoc writes a page for every module of the package; only core/ is the API.
exclude_patterns = ["friction_servo_ros.rst", "modules.rst", "friction_servo_ros.commands*",
                    "friction_servo_ros.arm.rst", "friction_servo_ros.arm_study.rst",
                    "friction_servo_ros.nodes*", "friction_servo_ros.recording*",
                    "friction_servo_ros.identify.rst", "friction_servo_ros.parameters.rst",
                    "friction_servo_ros.region.rst", "friction_servo_ros.resources.rst",
                    "friction_servo_ros.robustness.rst", "friction_servo_ros.study.rst",
                    "sphinx_output", "standard_docs", "__readme_include.rst", "standards.rst"]
# rosdoc2 also copies doc/ into user_docs/ for packages without a Sphinx project of their own.
exclude_patterns += ["user_docs", "user_docs.rst", "user_docs_*.rst"]
# Types of other libraries, which this offline build has no inventory for, and the string
# annotations of a dataclass's generated __init__, which autodoc shows unparsed.
nitpick_ignore_regex = [("py:class", r"(numpy|np|numpy\.typing|collections\.abc|collections)\..*"),
                        ("py:class", r"'.*")]
exclude_patterns += ["api_usage.md"]    # included by api.rst
copyright = "the friction_servo_ros authors; Apache-2.0"
