"""Chunk.concat: pieces of one run joined are the run advanced in one call, bit for bit."""

from dataclasses import fields

import numpy as np

from gear_dyn_ros.model import Chunk, Events, GearParams, Samples, Simulator

PARAMS = GearParams(omega_h=1.4, lambda_e=0.05)     # impacts: events in every piece


def _pieces(lengths):
    sim = Simulator(PARAMS, sample_rate=51200.0)
    return [sim.advance(x) for x in lengths]


def test_pieces_joined_equal_one_advance():
    whole = _pieces([0.012])[0]
    pieces = _pieces([0.003, 0.0045, 0.0045])
    joined = Chunk.concat(pieces)
    assert len(whole.events) > 0
    for name in ('samples', 'poincare', 'events'):
        a, b = getattr(whole, name), getattr(joined, name)
        for f in fields(a):
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=name)
    # each piece ends at its first step at or after its target: the span is the pieces'
    assert (joined.t_start, joined.t_end) == (pieces[0].t_start, pieces[-1].t_end)
    assert not joined.diverged
    assert joined.steps == sum(p.steps for p in pieces)


def test_one_piece_is_returned_as_it_is():
    piece = _pieces([0.002])[0]
    assert Chunk.concat([piece]) is piece
    assert Samples.concat([piece.samples]) is piece.samples
    assert Events.concat([piece.events]) is piece.events
