"""The controller registry (core/control/laws.py): each row declares what only its
controller reads, and the parameter tables take it from there."""
from exo_rmrctc.core.control.laws import LAWS
from exo_rmrctc.core.params import TABLES


def test_each_row_declares_the_gains_it_reads_or_uses_the_shared_ones():
    table = {p.name: p for p in TABLES['joint_controller']}
    shared = {'kp', 'ki', 'kv'}
    for law in LAWS.values():
        own = {p.name for p in law.params}
        for gain in filter(None, law.gains):
            assert gain in own or gain in shared, (law.name, gain)
        for param in law.params:
            assert table[param.name] is param, (law.name, param.name)   # the row's own


def test_no_two_rows_declare_one_parameter():
    names = [p.name for law in LAWS.values() for p in law.params]
    assert len(names) == len(set(names)), names
