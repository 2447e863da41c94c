"""Named records for the compiled kernels: what a kernel takes of an object, by name.

A record is a numba StructRef: inside a kernel its fields are read by name at the cost of a
pointer load, and from Python a call dispatches on one typed argument: less than the same
fields as separate arguments, and less than a namedtuple, which numba types field by field
at every call (bench/bench_simulate.py's stepped loop calls the kernels from Python every
period, and prints its speed against the compiled loop). Its arrays are the object's own,
shared, so the kernels update them in place and the object reads them directly; its
scalars are copied when the record is made.

Each module builds its records through a constructor compiled with cache=True
(`_new_<record>(*fields)`): the record class's own constructor would compile again in every
process, in each node's start-up.
"""
from numba.core import types
from numba.experimental import structref

__all__ = ['define']


def _preprocess_fields(self, fields):
    return tuple((name, types.unliteral(typ)) for name, typ in fields)


def define(module_globals, name, fields, doc=''):
    """Define record class `name` with these fields in the caller's module (module_globals:
    its globals()), where numba's cache finds its type again by name; returns the class."""
    module = module_globals['__name__']
    type_class = type(f'_{name}Type', (types.StructRef,),
                      {'preprocess_fields': _preprocess_fields, '__module__': module})
    structref.register(type_class)
    record = type(name, (structref.StructRefProxy,),
                  {'__module__': module, '__doc__': doc, '__slots__': ()})
    structref.define_proxy(record, type_class, list(fields))
    module_globals[type_class.__name__] = type_class
    module_globals[name] = record
    return record
