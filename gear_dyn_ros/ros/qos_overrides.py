"""``qos_overrides.<topic>.publisher.<policy>`` parameters of the node's stream publishers.

Why here and checked before rclpy starts: rclpy's ``QoSOverridingOptions`` declares one
read-only parameter per policy and topic when the publisher is created and applies the
command-line value as it comes.  A misspelt policy value ends in a RuntimeError traceback, a
negative depth in an RCLError from rcl, a depth written as a float (``1e12``) in an
InvalidParameterTypeException; and a policy that is not declared (rclpy's default set has no
``durability``) is dropped without a word.  The node's publishers declare all four policies
(:func:`options`), and :func:`check` validates every override naming one of them exactly as
rclpy will read it, so a bad value is one clear line at start-up and a good one is no warning.
"""

from __future__ import annotations

from typing import Any, Iterable, List, Sequence, Tuple

from rclpy.qos import QoSPolicyKind
from rclpy.qos_overriding_options import QoSOverridingOptions

from .. import contract

PREFIX = 'qos_overrides.'
ENTITY = 'publisher'
# What rclpy accepts (the policy enum's member, case-insensitive) minus 'unknown', which no
# publisher can be created with.
CHOICES = {
    'reliability': ('reliable', 'best_effort', 'system_default', 'best_available'),
    'durability': ('volatile', 'transient_local', 'system_default', 'best_available'),
    'history': ('keep_last', 'keep_all', 'system_default'),
}
# Fast DDS keeps the depth in an int32; 0 would leave it to the vendor's default.
MIN_DEPTH, MAX_DEPTH = 1, 2**31 - 1
POLICIES = tuple(CHOICES) + ('depth',)


def options() -> QoSOverridingOptions:
    """rclpy's default policies (history, depth, reliability) plus durability."""
    return QoSOverridingOptions(policy_kinds=(
        QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY,
        QoSPolicyKind.DURABILITY))


def namespace(ros_args: Sequence[str]) -> str:
    """The node namespace after a ``-r __ns:=/ns`` remap ('/' without one)."""
    ns = '/'
    for flag, value in zip(ros_args, ros_args[1:]):
        if flag in ('-r', '--remap') and value.startswith('__ns:='):
            ns = value.split(':=', 1)[1] or '/'
    return ns if ns.startswith('/') else '/' + ns


def publisher_topics(node_name: str, ns: str = '/') -> Tuple[str, ...]:
    """Absolute names of the publishers that take overrides (the streams and ~/spectrum)."""
    topics = list(contract.TOPICS.values()) + list(contract.DERIVED_TOPICS.values())
    return tuple(contract.resolve(t, node_name, ns) for t, _, _ in topics)


def flatten(name: str, value: Any) -> List[Tuple[str, Any]]:
    """A nested YAML mapping (``qos_overrides: {/t: {publisher: {depth: 5}}}``) as rcl reads
    it: one dotted name per leaf."""
    if not isinstance(value, dict):
        return [(name, value)]
    out: List[Tuple[str, Any]] = []
    for key, sub in value.items():
        out += flatten(f'{name}.{key}', sub)
    return out


def split(name: str, topics: Iterable[str]) -> Tuple[str, str]:
    """(topic, policy) of an override of one of ``topics``; ('', '') for any other name."""
    for topic in topics:
        head = f'{PREFIX}{topic}.{ENTITY}.'
        if name.startswith(head) and name[len(head):] in POLICIES:
            return topic, name[len(head):]
    return '', ''


def value_error(name: str, policy: str, value: Any) -> str:
    """Why rclpy could not use ``value`` for ``policy`` ('' if it can)."""
    if policy == 'depth':
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer() and \
                    MIN_DEPTH <= value <= MAX_DEPTH:
                return f'{name}: {value!r} is a floating-point value; write {int(value)}'
            return f'{name}: {value!r} is not an integer in [{MIN_DEPTH}, {MAX_DEPTH}]'
        if not MIN_DEPTH <= value <= MAX_DEPTH:
            return (f'{name}: {value} is outside [{MIN_DEPTH}, {MAX_DEPTH}] (the depth is the '
                    'number of messages the publisher keeps for late or slow readers)')
        return ''
    choices = CHOICES[policy]
    if not isinstance(value, str) or value.lower() not in choices:
        return f'{name}: {value!r} is not one of {", ".join(choices)}'
    return ''


def check(name: str, value: Any, topics: Sequence[str]) -> Tuple[List[str], List[str]]:
    """(errors, unknown names) of one command-line entry that starts with ``qos_overrides``.

    An unknown name is an override of a topic or policy no publisher of the node declares:
    rclpy ignores it, and the node says so.
    """
    errors: List[str] = []
    unknown: List[str] = []
    for leaf, leaf_value in flatten(name, value):
        topic, policy = split(leaf, topics)
        if not topic:
            unknown.append(leaf)
            continue
        reason = value_error(leaf, policy, leaf_value)
        if reason:
            errors.append(reason)
    return errors, unknown
