"""Session-wide test setup for gear_dyn_ros.

Runs at import time, before any test module imports rclpy, so that every node
created by the tests (in-process or in subprocesses, which inherit os.environ)
talks only on loopback and on a DDS domain of its own.
"""

import fcntl
import os
import random
import tempfile

import pytest

# Keep DDS discovery on this machine unless the user chose otherwise.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_STATIC_PEERS', '127.0.0.1')

# numba's parallel code runs on GNU OpenMP here (numba.threading_layer() == 'omp'), whose idle
# threads spin at every barrier before they sleep.  Beside the other pytest-xdist worker (and
# the nodes and CLIs the tests start) a spinning thread takes the core that the thread it waits
# for needs: the quick reproduction's sweeps took 116 s with the default policy against 11 s
# with 'passive' on 2 loaded cores (8 s on one thread), same bits.  Only scheduling changes.
os.environ.setdefault('OMP_WAIT_POLICY', 'passive')

# Domain ids Fast DDS can use on Linux without port clashes (REP 2000 / ROS 2 docs).
DOMAIN_IDS = list(range(1, 102)) + list(range(215, 233))
_DOMAIN_LOCK = None


def _claim_domain() -> int:
    """A ROS_DOMAIN_ID no other test session on this host holds (an flock per id).

    A random draw alone let two concurrent sessions share a domain, and then their nodes of the
    same name answered each other's parameter requests.  The lock lives as long as the session.
    """
    global _DOMAIN_LOCK
    ids = DOMAIN_IDS[:]
    random.SystemRandom().shuffle(ids)
    for domain in ids:
        path = os.path.join(tempfile.gettempdir(), f'gear_dyn_ros-domain-{domain}.lock')
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _DOMAIN_LOCK = fd
        return domain
    raise RuntimeError('every ROS_DOMAIN_ID is held by another test session on this host')


# GEAR_DYN_KEEP_DOMAIN=1 keeps the caller's ROS_DOMAIN_ID.  Every pytest-xdist worker is a
# process of its own and claims its own domain here (two workers' nodes have the same names).
if not os.environ.get('GEAR_DYN_KEEP_DOMAIN'):
    os.environ['ROS_DOMAIN_ID'] = str(_claim_domain())


# --- Random test order -------------------------------------------------------------------
# Modules are shuffled, then the tests inside each module (a module's fixtures are set up
# once either way); tests marked `last` stay at the end of their module, and modules with a
# test marked `slow` come first (so that parallel workers start on the long ones).  The seed
# is printed in the header; --random-seed=N or GEAR_DYN_TEST_SEED=N repeats an order, 'none'
# keeps file order.  --lf/--ff/--nf keep pytest's own order.
SEED_ENV = 'GEAR_DYN_TEST_SEED'
WORKERS_ENV = 'GEAR_DYN_TEST_WORKERS'
# `-n auto` runs at most this many workers: each one collects the whole suite and starts its
# own nodes, and beyond this the longest single tests bound the wall time anyway.
MAX_WORKERS = 8
# A test using a fixture of one of these scopes runs in the worker that runs the other tests
# of its module (xdist_group): a module's node is started once, and `last` stays last.
SHARED_SCOPES = ('class', 'module', 'package')


def pytest_addoption(parser):
    parser.addoption('--random-seed', default=None, metavar='N|none',
                     help=f'seed of the random test order (default: ${SEED_ENV} or a fresh '
                     "one, printed in the header); 'none' runs in file order")


def _order_seed(config):
    workerinput = getattr(config, 'workerinput', None)
    if workerinput is not None and 'gear_dyn_seed' in workerinput:
        return workerinput['gear_dyn_seed']
    value = config.getoption('--random-seed') or os.environ.get(SEED_ENV) or ''
    if value.lower() == 'none':
        return None
    if value:
        try:
            return int(value)
        except ValueError:
            raise pytest.UsageError(f'--random-seed / {SEED_ENV}: an integer or none, '
                                    f'not {value!r}')
    return random.SystemRandom().randrange(10**6)


def pytest_configure(config):
    config._gear_dyn_seed = _order_seed(config)
    config._gear_dyn_domains = {}


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    """xdist: every worker orders with the controller's seed (xdist needs equal collections)."""
    node.workerinput['gear_dyn_seed'] = node.config._gear_dyn_seed


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto`` (pytest.ini): the default suite in parallel (one worker more than CPUs),
    chosen paths in this process.

    A run of one file gains nothing from workers that each collect the whole selection;
    GEAR_DYN_TEST_WORKERS=N (or ``-n N``) chooses the count anyway, 0 = no workers.
    """
    value = os.environ.get(WORKERS_ENV, '').strip()
    if value:
        try:
            return max(0, int(value))
        except ValueError:
            raise pytest.UsageError(f'{WORKERS_ENV}: an integer, not {value!r}')
    if config.args_source == pytest.Config.ArgsSource.ARGS:
        return 0
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else os.cpu_count()
    cpus = cpus or 1
    # One worker more than CPUs: about a third of the suite's wall time is waiting (node
    # start-ups, DDS discovery, real-time runs, 1 Hz diagnostics), which the extra worker fills
    # (2 CPUs: 137 s on 2 workers, 110-118 s on 3; docs/explanation/testing.md).
    return min(cpus + 1, MAX_WORKERS) if cpus > 1 else 0


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    domain = getattr(node, 'workeroutput', {}).get('gear_dyn_domain')
    if domain:
        node.config._gear_dyn_domains[node.gateway.id] = domain


def pytest_sessionfinish(session):
    workeroutput = getattr(session.config, 'workeroutput', None)
    if workeroutput is not None:
        workeroutput['gear_dyn_domain'] = os.environ.get('ROS_DOMAIN_ID', '')


def _seed_line(config):
    seed = config._gear_dyn_seed
    if seed is None:
        return 'test order: file order (--random-seed=none)'
    line = f'test order: random, seed {seed} (repeat with --random-seed={seed})'
    if getattr(config.option, 'numprocesses', None):
        # Each worker runs a subsequence of the one collection order; one process runs it all.
        line += '; every worker ran a part of that order in sequence, add -n 0 to run it whole'
    return line


def _domain_line(config):
    line = 'ROS_DOMAIN_ID={} ROS_AUTOMATIC_DISCOVERY_RANGE={} ROS_STATIC_PEERS={}'.format(
        os.environ.get('ROS_DOMAIN_ID', ''), os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', ''),
        os.environ.get('ROS_STATIC_PEERS', ''))
    if getattr(config.option, 'numprocesses', None):
        line += ' (this process; every xdist worker claims a domain of its own)'
    return line


def pytest_report_header(config):
    return [_seed_line(config), _domain_line(config)]


def _shares_a_fixture(item) -> bool:
    info = getattr(item, '_fixtureinfo', None)
    if info is None:
        return False
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if defs and defs[-1].scope in SHARED_SCOPES:
            return True
    return False


def _order(items, seed):
    rng = random.Random(seed)
    modules = {}
    for item in items:
        modules.setdefault(item.nodeid.split('::')[0], []).append(item)
    groups = list(modules.values())
    rng.shuffle(groups)
    for group in groups:
        rng.shuffle(group)
        # @pytest.mark.last: ends a resource the module shares (e.g. stops its node).
        group.sort(key=lambda item: item.get_closest_marker('last') is not None)
    # Modules holding a long test first: a worker that starts one late sets the wall time.
    groups.sort(key=lambda g: not any(it.get_closest_marker('slow') for it in g))
    return [item for group in groups for item in group]


def pytest_collection_modifyitems(session, config, items):
    seed = config._gear_dyn_seed
    opt = config.option
    if seed is not None and not (getattr(opt, 'lf', False) or getattr(opt, 'failedfirst', False)
                                 or getattr(opt, 'newfirst', False)):
        items[:] = _order(items, seed)
    for item in items:
        if _shares_a_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split('::')[0]))


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    terminalreporter.write_line(_seed_line(config))
    domains = config._gear_dyn_domains
    if domains:
        terminalreporter.write_line('xdist workers: ' + ', '.join(
            f'{w} ROS_DOMAIN_ID={d}' for w, d in sorted(domains.items())))


# --- No silent skips in CI ---------------------------------------------------------------
def _in_ci() -> bool:
    return os.environ.get('CI', '').strip().lower() in ('1', 'true', 'yes')


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if rep.skipped and _in_ci() and not hasattr(rep, 'wasxfail'):
        reason = rep.longrepr[2] if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        rep.outcome = 'failed'
        rep.longrepr = f'skipped while CI=true (a skip must not hide a missing check): {reason}'
