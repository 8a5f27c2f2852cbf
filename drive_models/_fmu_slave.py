"""The FMI 2.0 co-simulation slave of the mill drive (packed into the FMU by :func:`drive_models.fmu.export_fmu`).

Inputs are held over each communication step; inside it the drive advances with fixed RK4 substeps
(:func:`drive_models.system.advance`), exactly as :func:`drive_models.system.cosimulate` does in Python.
The FMU's resources hold copies of ``drive_models`` and of the two ``dem`` modules it needs, so it runs
in any FMI 2.0 importer with a Python 3 interpreter that has numpy and scipy.
"""
import os
import sys

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

class MillDrive(Fmi2Slave):
    """A mill main drive: converter (V/f or field-oriented), induction motor (dq or reduced), gearbox, mill load.
    The seed-003 drive unless the FMU's resources carry an exported drive's parameters (drive_params.pkl)."""

    author = "milltwin"
    description = "Mill main drive (V/f + induction motor + drive train + Morrell load or torque input), SI units"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        res = self.resources
        if res and os.path.isdir(res) and res not in sys.path:
            sys.path.insert(0, res)
        from milltwin.drive_models.drive import DRIVE_OUTPUT_DESCRIPTIONS, DRIVE_OUTPUTS
        from milltwin.drive_models.drivetrain import SEED003_START_SPEED_RAD_S

        self._outputs = DRIVE_OUTPUTS
        self.fidelity = 1                 # 1: dq motor, 0: reduced (steady-state) motor
        self.substep_s = 1e-3             # RK4 substep [s]
        self.initial_mill_speed_rad_s = SEED003_START_SPEED_RAD_S
        self.initial_filling_fraction = 0.42
        self.liner_wear_state = 0.0
        self.ramp_rate_Hz_s = 2.0
        self.mill_speed_setpoint_rad_s = SEED003_START_SPEED_RAD_S
        self.filling_fraction = 0.42
        self.builtin_load = True          # True: the built-in Morrell load of the filling; False: load_torque_N_m
        self.load_torque_N_m = 0.0        # the importer's charge torque at the mill (used when builtin_load is False)
        for name in DRIVE_OUTPUTS:
            setattr(self, name, 0.0)
        self._system = None
        self._x = None
        par = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(Integer("fidelity", description="1: 5th-order dq motor, 0: reduced", **par))
        self.register_variable(Real("substep_s", description="RK4 substep [s]", **par))
        self.register_variable(Real("initial_mill_speed_rad_s", description="initial steady mill speed [rad/s]", **par))
        self.register_variable(Real("initial_filling_fraction", description="initial filling [-]", **par))
        self.register_variable(Real("liner_wear_state", description="liner wear state w [-]", **par))
        self.register_variable(Real("ramp_rate_Hz_s", description="V/f frequency ramp [Hz/s] of the seed-003 drive "
                                                              "(an exported drive keeps its own control settings)", **par))
        self.register_variable(Boolean("builtin_load", description="true: the built-in Morrell load of the filling; "
                                                                   "false: the load_torque_N_m input", **par))
        self.register_variable(Real("mill_speed_setpoint_rad_s", causality=Fmi2Causality.input,
                                    description="mill speed setpoint [rad/s]"))
        self.register_variable(Real("filling_fraction", causality=Fmi2Causality.input, description="charge filling [-]"))
        self.register_variable(Real("load_torque_N_m", causality=Fmi2Causality.input,
                                    description="charge torque at the mill [N m], held over the step (when "
                                                "builtin_load is false)"))
        for name in DRIVE_OUTPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        description=DRIVE_OUTPUT_DESCRIPTIONS[name]))

    def _build(self):
        import numpy as np

        from milltwin.drive_models.drive import equilibrium, seed003_vf_drive

        from milltwin.drive_models.drive import vf_drive
        from milltwin.drive_models.drivetrain import MillLoad

        fid = "dq" if int(self.fidelity) == 1 else "reduced"
        params = os.path.join(self.resources or "", "drive_params.pkl")
        if self.resources and os.path.isfile(params):
            # an exported drive (drive_models.fmu.export_fmu(system=...)): its own motor, train, load, control
            import pickle

            from milltwin.drive_models.drive import DriveParams

            with open(params, "rb") as fh:
                d = pickle.load(fh)
            P = DriveParams(d["motor"], d["drivetrain"], d["load"], d["control"], d["converter"])
        else:
            base = seed003_vf_drive(fid, liner_wear_state=float(self.liner_wear_state),
                                    ramp_rate_Hz_s=float(self.ramp_rate_Hz_s))
            P = base.params
        morrell = P.load.power

        def power(speed, filling):
            # co-simulation coupling: an importer with its own mill model (a surrogate table) gives the
            # charge torque, held over the communication step
            if self.builtin_load:
                return morrell(speed, filling)
            return float(self.load_torque_N_m) * speed

        from milltwin.drive_models.drive import foc_drive
        from milltwin.drive_models.vfd import FocControl

        load = MillLoad(power, P.load.standstill_speed_rad_s)
        if isinstance(P.control, FocControl):         # field-oriented control runs on the dq motor
            self._system = foc_drive(P.motor, P.drivetrain, load, control=P.control, converter=P.converter)
        else:
            self._system = vf_drive(P.motor, P.drivetrain, load, control=P.control, converter=P.converter,
                                    fidelity=fid)
        self._x = equilibrium(self._system, [self.initial_mill_speed_rad_s, self.initial_filling_fraction])
        self._publish(0.0, np.array([self.mill_speed_setpoint_rad_s, self.filling_fraction]))

    def _publish(self, t, u):
        y = self._system.output(t, self._x, u)
        for name, v in zip(self._outputs, y):
            setattr(self, name, float(v))

    def exit_initialization_mode(self):
        self._build()

    def do_step(self, current_time, step_size):
        import numpy as np

        from milltwin.drive_models.system import advance

        if self._system is None:
            self._build()
        u = np.array([self.mill_speed_setpoint_rad_s, self.filling_fraction], dtype=float)
        n = max(1, int(round(step_size / self.substep_s)))
        self._x = advance(self._system, self._x, current_time, step_size, u, n)
        self._publish(current_time + step_size, u)
        return True
