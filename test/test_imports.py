"""
No import cycle in the package, function-local imports included, found by reading the sources.

Rule: module A depends on each delta_balance module its ``import`` statements name, wherever
they stand (in a function too).  ``from P import name`` names ``P.name`` if that is a module,
else ``P``.  A package is the module of its ``__init__.py``.  Naming ``a.b.c`` does not name
its parents ``a`` and ``a.b``: Python runs their ``__init__`` first, but a half-run package
still hands out its submodules, so a package that re-exports its submodules is no cycle with
them.  A module that takes a name from a package whose ``__init__`` (directly or not) imports
that module back names the package, and that is a cycle.
"""

import ast
import graphlib
from pathlib import Path

import delta_balance

PACKAGE = 'delta_balance'
ROOT = Path(delta_balance.__file__).parent


def package_sources():
    """Map each module of the package to its source."""
    sources = {}
    for path in sorted(ROOT.rglob('*.py')):
        parts = (PACKAGE,) + path.relative_to(ROOT).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        sources['.'.join(parts)] = path.read_text(encoding='utf-8')
    return sources


def imported_modules(module, source, modules, is_package):
    """Return the modules of ``modules`` that ``source`` (of ``module``) imports."""
    found = set()
    for node in ast.walk(ast.parse(source, filename=module)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = module.split('.')
                anchor = anchor[:len(anchor) - node.level + (1 if is_package else 0)]
                base = '.'.join(anchor + ([base] if base else []))
            for alias in node.names:
                named = f'{base}.{alias.name}'
                found.add(named if named in modules else base)
    return {name for name in found if name in modules}


def import_graph(sources, packages=()):
    """Map each module to the package modules it imports; ``packages`` are ``__init__`` ones."""
    modules = set(sources)
    return {module: imported_modules(module, source, modules, module in packages)
            for module, source in sources.items()}


def find_cycle(graph):
    """Return a cycle of ``graph``, each module importing the next, the first one last too."""
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as error:
        return error.args[1][::-1]  # graphlib lists each module after the ones it imports
    return None


def test_the_package_has_no_import_cycle():
    sources = package_sources()
    packages = {module for module in sources
                if (ROOT.joinpath(*module.split('.')[1:]) / '__init__.py').exists()}
    graph = import_graph(sources, packages)
    assert 'delta_balance.sim' in graph['delta_balance']  # imported in a function
    cycle = find_cycle(graph)
    assert cycle is None, 'import cycle: ' + ' -> '.join(cycle)


def test_a_cycle_through_a_function_local_import_is_found():
    sources = {
        'delta_balance': 'from delta_balance.a import f\n',
        'delta_balance.a': 'def f():\n    from delta_balance.b import g\n    return g()\n',
        'delta_balance.b': 'import math\n\n\ndef g():\n    from delta_balance import a\n',
    }
    cycle = find_cycle(import_graph(sources, {'delta_balance'}))
    assert cycle is not None
    assert {'delta_balance.a', 'delta_balance.b'} <= set(cycle)


def test_a_package_re_exporting_its_submodules_is_no_cycle_but_importing_it_back_is():
    sources = {
        'delta_balance': 'from delta_balance.sim import simulate\n',
        'delta_balance.sim': 'from delta_balance.sim.run import simulate\n',
        'delta_balance.sim.run': 'from . import scene\n',
        'delta_balance.sim.scene': 'X = 1\n',
    }
    packages = {'delta_balance', 'delta_balance.sim'}
    assert import_graph(sources, packages)['delta_balance.sim.run'] == {'delta_balance.sim.scene'}
    assert find_cycle(import_graph(sources, packages)) is None
    sources['delta_balance.sim.scene'] = 'from delta_balance.sim import simulate\n'
    assert find_cycle(import_graph(sources, packages)) == [
        'delta_balance.sim', 'delta_balance.sim.run', 'delta_balance.sim.scene',
        'delta_balance.sim']
