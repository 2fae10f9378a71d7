"""Heat in a packing of soft/stiff particles (docs/thermal.md): which patterns the heaters can
hold and at what power, how a switch runs in time, and the model's constants fitted to logs.

A package of its own: it takes a packing as a network of contacts (granforce.thermal.network)
and knows nothing of how the packing was solved; granforce.design.heat builds that network from a
solved state."""
from granforce.thermal.network import ThermalNetwork, isolated, network_from_contacts
from granforce.thermal.params import ThermalParams
from granforce.thermal.schedule import SwitchHeat, plan_switch
from granforce.thermal.steady import Hold, hold, hold_many, steady_temperatures
from granforce.thermal.transient import Stage, Transient, integrate

__all__ = ["Hold", "Stage", "SwitchHeat", "ThermalNetwork", "ThermalParams", "Transient", "hold", "hold_many",
           "integrate", "isolated", "network_from_contacts", "plan_switch", "steady_temperatures"]
