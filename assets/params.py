"""Dagster run config made from the domain dataclasses' fields (skillbank.parameters): one
source for each setting's default, unit and description, shown in the Launchpad as written
there."""

from __future__ import annotations

import types
import typing

import dagster as dg
import pydantic
from pydantic import Field

from skillbank.parameters import parameters


def _config_type(annotation):
    """The annotation in the types Dagster's config knows: a tuple as a list of its items'
    type, also inside ``X | None``."""
    args = typing.get_args(annotation)
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        (inner,) = [a for a in args if a is not type(None)]
        return _config_type(inner) | None
    if typing.get_origin(annotation) is tuple:
        return types.GenericAlias(list, args[0])  # list[args[0]], made at run time
    return annotation


def config_class(domain, name: str, doc: str, exclude: typing.Iterable[str] = (), **extra) -> type[DomainConfig]:
    """A ``dg.Config`` with a field per setting of the dataclass ``domain`` (less
    ``exclude``, which are set elsewhere) and ``extra`` fields ``name=(type, Field(...))``;
    its ``to_domain()`` gives the dataclass (lists back as tuples), without the extras."""
    fields: dict[str, typing.Any] = {}  # name -> (type, Field), as pydantic.create_model takes them
    for p in parameters(domain, exclude):
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        unit = f" ({p.unit})" if p.unit else ""
        fields[p.name] = (_config_type(p.type), Field(default, description=p.description + unit))
    model = pydantic.create_model(name, __base__=DomainConfig, __doc__=doc, **fields, **extra)
    model.domain, model.settings = domain, tuple(fields)
    return model


class DomainConfig(dg.Config):
    """A run config made by ``config_class``."""

    domain: typing.ClassVar[type]
    settings: typing.ClassVar[tuple[str, ...]]

    if typing.TYPE_CHECKING:  # the fields config_class adds: each domain's own settings

        def __getattr__(self, name: str) -> typing.Any: ...

    def to_domain(self):
        """The domain dataclass of these settings (lists back as tuples), without the extras."""
        values = self.model_dump()
        return self.domain(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in values.items() if k in self.settings}
        )


def config_table(params: type[DomainConfig]) -> str:
    """An asset's run config as the docs show it: each setting with its default, unit and
    meaning, from the same fields the Launchpad shows (the extras first)."""
    from skillbank.parameters import parameter_table

    domain_fields = {p.name for p in parameters(params.domain)}
    lines = parameter_table(params.domain, exclude=domain_fields - set(params.settings)).splitlines()
    extras = [
        f"| `{name}` | `{str(field.default).lower()}` | - | {field.description} |"
        for name, field in params.model_fields.items()
        if name not in params.settings
    ]
    return "\n".join(lines[:2] + extras + lines[2:])


def documented_configs() -> dict[str, type[DomainConfig]]:
    """The run config of each configurable asset, by the asset name the docs' blocks use."""
    from assets.library import AugmentParams, LibraryParams
    from assets.preprocess import PreprocessParams
    from assets.recognition import RecognitionParams
    from assets.segmentation import SegmentParams

    return {
        "preprocessed": PreprocessParams,
        "skill_library": LibraryParams,
        "training_set": AugmentParams,
        "skill_classifier": RecognitionParams,
        "segmentation": SegmentParams,
    }


PARAMETERS_BLOCK = "skillbank parameters"  # <!-- skillbank parameters: ASSET --> ... <!-- end --> in the docs


def parameter_blocks() -> dict[str, str]:
    """Each ``<!-- skillbank parameters: ASSET -->`` block's text."""
    return {name: config_table(params) for name, params in documented_configs().items()}
