"""The package as ROS tools see it: package.xml's depends and the launch file (no launch)."""

import ast
from pathlib import Path
import re
import xml.etree.ElementTree as ElementTree

from delta_balance.demo.processes import NODES

REPO = Path(__file__).resolve().parent.parent
LAUNCH_FILE = REPO / 'launch' / 'delta_balance.launch.py'


def imported_modules(folder):
    """Top-level names of every module imported by the Python files below ``folder``."""
    names = set()
    for path in folder.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                names.add(node.module.split('.')[0])
    return names


def test_every_interface_package_imported_is_an_exec_depend():
    depends = {element.text for element in ElementTree.parse(REPO / 'package.xml').getroot()
               if element.tag in ('exec_depend', 'depend')}
    imported = imported_modules(REPO / 'delta_balance') | imported_modules(REPO / 'launch')
    interfaces = {name for name in imported if re.search(r'_(msgs|interfaces|srvs)$', name)}
    assert interfaces >= {'geometry_msgs', 'rcl_interfaces', 'trajectory_msgs'}
    ros_packages = interfaces | (imported & {'rclpy', 'launch', 'launch_ros',
                                             'ament_index_python'})
    assert ros_packages - depends == set()


def test_package_xml_says_what_the_package_is():
    description = ElementTree.parse(REPO / 'package.xml').getroot().find('description').text
    assert 'shaking' in description.lower() and 'ball' not in description.lower()


def launched_nodes():
    """Return (executable, parameter files) of each launch_ros Node in the launch file."""
    tree = ast.parse(LAUNCH_FILE.read_text(encoding='utf-8'))
    nodes = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, 'id', None) == 'Node':
            keywords = {keyword.arg: keyword.value for keyword in call.keywords}
            files = [constant.value for constant in ast.walk(keywords['parameters'])
                     if isinstance(constant, ast.Constant) and str(constant.value)
                     .endswith('.yaml')]
            nodes.append((keywords['executable'].value, tuple(files)))
    return nodes


def test_the_launch_file_starts_what_the_demo_starts_with_the_same_parameter_files():
    nodes = launched_nodes()
    assert [executable for executable, _ in nodes] == list(NODES)
    for executable, files in nodes:
        assert files == (f'{executable}.yaml',)  # the demo's NodeProcesses.start takes these
        assert (REPO / 'config' / files[0]).is_file()


def test_the_launch_file_takes_a_namespace_for_every_node():
    source = LAUNCH_FILE.read_text(encoding='utf-8')
    tree = ast.parse(source)
    arguments = [call for call in ast.walk(tree) if isinstance(call, ast.Call)
                 and getattr(call.func, 'id', None) == 'DeclareLaunchArgument']
    assert [call.args[0].value for call in arguments] == ['namespace']
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, 'id', None) == 'Node':
            namespace = {keyword.arg: keyword.value for keyword in call.keywords}['namespace']
            assert ast.unparse(namespace) == 'namespace'
