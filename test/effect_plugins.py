"""A user's effect, written outside the package: what a lab adds when the library lacks it
(the out-of-library twin experiment registers it by ``plugins: [test.effect_plugins:Bulldozing]``)."""
import numpy as np

from screw_vehicle_sim.diagnosis.effects import Effect, Parameter


class Bulldozing(Effect):
    """Grains heaped in front of the pontoons are pushed along: an inertial drag c v^2 on the
    craft against its forward velocity, growing with the square of the speed."""

    name = "bulldozing"
    acts_on = "craft forces"
    parameters = (Parameter("drag_coefficient", "N s^2/m^2", 0.0, 0.0, 500.0, 30.0),)

    def external_load(self, values, model):
        c = float(values["drag_coefficient"])
        k = len(model.inertia.rotors)

        def load(state, inertia):
            v = float(state.v[0])
            return np.concatenate([[-c * v * abs(v), 0.0, 0.0], np.zeros(3 + k)])

        return load
