"""``lowg-evolve``'s run flags, made from :class:`~lowg_evolution.run_config.RunConfig`'s
fields: every field has one (``--field-name``), whose ``--help`` is the field's docstring
and default, so a new field of the run config is a new flag with nothing typed twice.

- a scalar field (``int``, ``float``, ``str``, optional or not) takes one value;
  ``task``, ``arch`` and ``algo`` list the registries' names as choices;
- a ``bool`` field is a pair, ``--name`` / ``--no-name``;
- a mapping field (``reward``, ``rover``, ``hyper``, ``controller``) takes
  ``KEY=VALUE``, repeatable, the value read as a YAML scalar; a dotted key
  (``--controller snn.neuron_model=lif``) is a nested one. The flags' keys are merged over
  the preset's mapping.

A flag not given is None and leaves the preset's (or the default) value; a refused value
names its flag (``--steps: expected int >= 1, got int (0)``).
"""
import argparse
import dataclasses
import typing

from lowg_evolution import optimizers
from lowg_evolution.run_config import ConfigError, RunConfig
from lowg_rover_sim.base.cli import UserError
from lowg_rover_sim.base.typed_config import field_docs
from lowg_rover_sim.config import PHYSICS
from lowg_rover_sim.tasks import task_names
from lowg_snn_controller.policy import ARCHITECTURES

EXAMPLES = {'reward': 'survival_reward=0.5', 'rover': 'leg_stiffness_nm_per_rad=0',
            'hyper': 'F=0.5', 'controller': 'snn.neuron_model=lif'}
"""An example ``KEY=VALUE`` per mapping field, for the help and the refusals."""


def _choices(name: str):
    return {'task': task_names, 'arch': lambda: tuple(ARCHITECTURES),
            'algo': optimizers.names, 'physics': lambda: PHYSICS}.get(name, lambda: None)()


def _scalar_type(tp):
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return args[0] if args else tp


def mapping_fields() -> tuple[str, ...]:
    """The run config's mapping-valued fields (their flags take ``KEY=VALUE``)."""
    hints = typing.get_type_hints(RunConfig)
    return tuple(f.name for f in dataclasses.fields(RunConfig)
                 if hints[f.name] is dict or typing.get_origin(hints[f.name]) is dict)


def add_run_config_flags(parser: argparse.ArgumentParser) -> None:
    """Add one flag per :class:`RunConfig` field to ``parser`` (dest: the field's name)."""
    hints, docs, defaults = typing.get_type_hints(RunConfig), field_docs(RunConfig), \
        RunConfig()
    for f in dataclasses.fields(RunConfig):
        flag, tp = '--' + f.name.replace('_', '-'), hints[f.name]
        default = getattr(defaults, f.name)
        shown = 'null' if default is None else str(default).lower() \
            if isinstance(default, bool) else default
        help_text = f'{docs[f.name]} (default: {shown})'.replace('%', '%%')
        if tp is bool:
            parser.add_argument(flag, dest=f.name, action='store_true', default=None,
                                help=help_text)
            parser.add_argument('--no-' + f.name.replace('_', '-'), dest=f.name,
                                action='store_false', help=f'not {flag}')
        elif f.name in mapping_fields():
            parser.add_argument(flag, dest=f.name, metavar='KEY=VALUE', action='append',
                                default=[], help=f'{docs[f.name]} Repeatable, e.g. {flag} '
                                f'{EXAMPLES.get(f.name, "key=1")}.'.replace('%', '%%'))
        else:
            choices = _choices(f.name)
            parser.add_argument(flag, dest=f.name, type=_scalar_type(tp), choices=choices,
                                metavar=None if choices else f.name.upper(), help=help_text)


def key_values(items: list[str], flag: str) -> dict:
    """``['a=1', 'b=0.5', 'c.d=x']`` -> ``{'a': 1, 'b': 0.5, 'c': {'d': 'x'}}`` (values read
    as YAML scalars; a dotted key is nested)."""
    import yaml

    out: dict = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key.strip():
            example = EXAMPLES.get(flag.lstrip('-'), 'key=1')
            raise UserError(f'{flag} {item!r}: expected KEY=VALUE, e.g. {flag} {example}')
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError:
            raise UserError(f'{flag} {item!r}: {value!r} is not a number') from None
        *parents, leaf = key.strip().split('.')
        node = out
        for parent in parents:
            node = node.setdefault(parent, {})
            if not isinstance(node, dict):
                raise UserError(f'{flag} {item!r}: {parent!r} is given a value already')
        node[leaf] = parsed
    return out


def _merged(base: dict, overrides: dict) -> dict:
    out = dict(base)
    for key, value in overrides.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) \
            and isinstance(out.get(key), dict) else value
    return out


def scalar_flags(args: argparse.Namespace) -> dict:
    """The scalar and bool fields' flags as given (None: not given)."""
    return {f.name: getattr(args, f.name) for f in dataclasses.fields(RunConfig)
            if f.name not in mapping_fields()}


def with_overrides(config: RunConfig, **flags: dict) -> RunConfig:
    """``config`` with each mapping flag's keys (field name -> ``key_values``) merged over
    its own mapping; a refusal names the flag."""
    for name, overrides in flags.items():
        if not overrides:
            continue
        try:
            config = dataclasses.replace(config, **{name: _merged(getattr(config, name),
                                                                  overrides)})
        except ConfigError as error:
            raise ConfigError(f'--{name}: {error}') from None
    return config


def mapping_flags(args: argparse.Namespace) -> dict:
    """Each mapping field's flags, parsed: field name -> nested dict."""
    return {name: key_values(getattr(args, name), f'--{name}') for name in mapping_fields()}
