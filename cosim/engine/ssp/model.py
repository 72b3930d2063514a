"""The system of FMUs as data: components, connections, the system's inputs, parameter
sets, and the problems found in a description. Its one reason to change: what a system
is (the SSP 1.0 concepts this master supports).

Plain frozen data, no FMU loaded; `cosim.engine.ssp.read` makes it from SSP files,
`cosim.car.system` from code, and `cosim.engine.ssp.check` compares it with the FMUs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Mapping, Optional, Tuple, Union

__all__ = ["SSD_FILE_NAME", "FMU_TYPE", "TEMP_PREFIX", "NAMESPACES", "Value", "ParameterSet",
           "Connection", "Component", "System", "Problem", "relative_label"]

#: Name of the system structure description at the root of an SSP.
SSD_FILE_NAME = "SystemStructure.ssd"
#: The SSP component type of an FMU (the default of ``ssd:Component/@type``).
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: Prefix of the temporary folders that `open_system` unpacks ``.ssp`` archives into.
TEMP_PREFIX = "mrsc_ssp_"
#: The XML namespaces of SSP 1.0, by their usual prefixes
NAMESPACES = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}

Value = Union[float, int, bool, str]
ParameterSet = Dict[Tuple[Optional[str], str], Value]


@dataclass(frozen=True)
class Connection:
    """One connection ``start_element.start_connector -> end_element.end_connector``.

    An element of ``None`` is the system itself: ``Connection(None, "road_FL", "vehicle",
    "road_FL")`` feeds the system input connector ``road_FL`` to the vehicle.
    """

    start_element: Optional[str]
    start_connector: str
    end_element: Optional[str]
    end_connector: str
    #: ``ssc:LinearTransformation`` (Real connections): ``end = factor * start + offset``,
    #: applied after any unit conversion (SSP 1.0, SystemStructureCommon.xsd)
    factor: float = 1.0
    offset: float = 0.0
    #: ``suppressUnitConversion="true"``: the value passes in the start's unit
    suppress_unit_conversion: bool = False

    @property
    def start(self) -> str:
        """``element.connector`` of the start, or the bare connector name of the system."""
        return _dotted(self.start_element, self.start_connector)

    @property
    def end(self) -> str:
        """``element.connector`` of the end, or the bare connector name of the system."""
        return _dotted(self.end_element, self.end_connector)

    def __str__(self) -> str:
        return f"{self.start} -> {self.end}"


@dataclass(frozen=True)
class Component:
    """One FMU instance of the system: its instance name and its ``.fmu`` file (absolute;
    inside the unpacked SSP folder when the system came from an ``.ssp``)."""

    name: str
    fmu: Path


@dataclass(frozen=True)
class System:
    """A system of FMUs as read from an SSD: plain data, no FMU loaded.

    Attributes
    ----------
    name : str
        The SSD's system name.
    root : Path
        Folder the component sources are relative to (the unpacked SSP, the folder that
        holds the SSD).
    components : tuple of Component
        In the SSD's order.
    connections : tuple of Connection
        In the SSD's order.
    inputs : tuple of str
        Names of the system's input connectors (fed by the master, e.g. the road).
    parameter_sets : dict
        ``{set name: {(component, variable): value}}``; values are ``float`` (Real),
        ``int`` (Integer; Enumeration: the value of the item an ``ssv:Enumeration`` names),
        ``bool`` (Boolean) or ``str``. Every ``.ssv`` in ``resources/`` and every set bound
        in the SSD, keyed by the ``ParameterSet``'s ``name``; a set of the component-level
        bindings and a file of the same name are one set if they agree where both give a
        value.
    default_parameter_set : str or None
        Name of the set that the SSD's system-level ``ParameterBinding`` applies.
    ssd_connectors : dict
        ``{element or None (the system): {connector: (kind, type or None)}}`` as declared
        in the SSD; `check_system` compares them with the FMUs. Empty for a system built in
        code.
    source : Path or None
        The file or folder the system was read from, for messages.
    connector_units, units : dict
        The units the SSD's connectors declare and the SSD's unit definitions, from which
        `connection_maps` converts between connectors of different units.
    """

    name: str
    root: Path
    components: tuple
    connections: tuple
    inputs: Tuple[str, ...]
    parameter_sets: Dict[str, ParameterSet]
    default_parameter_set: Optional[str]
    ssd_connectors: Mapping = field(default_factory=dict)
    source: Optional[Path] = None
    #: ``{element or None: {connector: unit name}}``: the units the SSD's connectors declare
    #: (``<ssc:Real unit="mm"/>``)
    connector_units: Mapping = field(default_factory=dict)
    #: ``{unit name: BaseUnit exponents and factor, offset}`` from the SSD's ``ssd:Units``
    #: (``{"m": 1, "factor": 0.001, "offset": 0.0}``; exponents not given are 0)
    units: Mapping = field(default_factory=dict)

    def component(self, name: str) -> Component:
        """The component called ``name``; ``KeyError`` naming the known ones otherwise."""
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(f"no component {name!r} in system {self.name!r}; components: "
                       + ", ".join(c.name for c in self.components))


@dataclass(frozen=True)
class Problem:
    """One problem of a system description, located at a component (``element``) and a
    connector or variable; either may be ``None`` (``None`` element with a connector: a
    connector of the system itself; both ``None``: the file as a whole)."""

    element: Optional[str]
    connector: Optional[str]
    message: str

    def __str__(self) -> str:
        if self.element is None and self.connector is None:
            return self.message
        return f"{_dotted(self.element, self.connector)}: {self.message}"


def _dotted(element: Optional[str], connector: Optional[str]) -> str:
    if element is None:
        return connector or ""
    if connector is None:
        return element
    return f"{element}.{connector}"


def relative_label(path: Path, root: Path) -> str:
    """``path`` for a message: relative to the system's ``root`` where it is inside it."""
    try:
        return path.relative_to(root.absolute()).as_posix()
    except ValueError:
        return str(path)
