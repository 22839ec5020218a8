"""The paper's two scenarios (§4.2, §4.3) and four cases, as plain data (numpy only)."""

import math
from dataclasses import asdict, dataclass, field
from typing import Optional

SCENARIOS = ('regular', 'singular')
CASES = (1, 2, 3, 4)
CASE_SATURATION = {1: 'none', 2: 'direct', 3: 'directional', 4: 'directional'}
CASE_LABEL = {1: 'ideal (unconstrained)', 2: 'direct saturation', 3: 'directionality-preserving',
              4: 'SM auto-regulation'}


@dataclass(frozen=True)
class CaseConfig:
    """Everything one run needs. Units: m, rad, s."""

    scenario: str
    case: int
    path_start: tuple          #: p_ref(0) = [x y z alpha beta gamma]
    robot_start: tuple         #: p(0), solved by IK (right arm, elbow up)
    orientation: str           #: HelixPath orientation profile
    saturation: str            #: 'none' | 'direct' | 'directional'
    q_dot_max: float           #: symmetric joint speed limit, rad/s
    sample_time: float         #: Ts, s
    lambda_dot: float          #: constant lambda_dot (cases 1-3) or lambda_dot_d (case 4), 1/s
    supervised: bool           #: case 4: the SM supervisor conditions lambda_dot
    a_f: Optional[float] = None  #: filter bandwidth, rad/s (case 4)
    gain: float = 10.0         #: Kp, 1/s
    eps: float = 1e-5          #: eq. (24) determinant bound
    ik_config: str = 'run'     #: right arm, elbow up, wrist not flipped
    lambda_end: float = 2.0 * math.pi
    max_time: float = 30.0     #: give up (and report) if lambda has not reached its end by then
    extra: dict = field(default_factory=dict)

    @property
    def name(self):
        return f'{self.scenario}-case{self.case}'

    def to_dict(self):
        return asdict(self)


def paper_case(scenario, case):
    """The configuration of §4.2 (``regular``) or §4.3 (``singular``), case 1..4."""
    if scenario not in SCENARIOS:
        raise ValueError(f'scenario {scenario!r} is not one of {SCENARIOS}')
    if case not in CASES:
        raise ValueError(f'case {case!r} is not one of {CASES}')
    supervised = case == 4
    if scenario == 'regular':
        common = dict(
            path_start=(0.58, -0.15, 0.14, 0.0, math.pi, 0.0),
            # beta(0) = pi - 0.2 (printed as 2.94)
            robot_start=(0.68, -0.25, 0.19, 0.2, math.pi - 0.2, 0.1),
            orientation='constant', q_dot_max=0.5)
        # Cases 1-3 take exactly as long as case 4: 5 s (lambda_dot printed as 1.26 = 2 pi / 5).
        timing = (dict(sample_time=1e-3, lambda_dot=5.0, a_f=5.0) if supervised
                  else dict(sample_time=2.5e-3, lambda_dot=2.0 * math.pi / 5.0))
    else:
        start = (0.57, -0.15, 0.07, 0.0, math.pi / 2.0, 0.0)
        common = dict(path_start=start, robot_start=start, orientation='wrist_singularity', q_dot_max=2.0)
        timing = (dict(sample_time=0.25e-3, lambda_dot=12.0, a_f=150.0) if supervised
                  else dict(sample_time=2.5e-3, lambda_dot=3.1))
    return CaseConfig(scenario=scenario, case=case, saturation=CASE_SATURATION[case],
                      supervised=supervised, **common, **timing)


def select(scenario='all', case='all'):
    """Configurations for ``--scenario`` / ``--case`` values (a name or ``'all'``)."""
    scenarios = SCENARIOS if scenario == 'all' else (scenario,)
    cases = CASES if case == 'all' else (int(case),)
    return [paper_case(s, c) for s in scenarios for c in cases]


#: Table 1 of the paper (regular scenario): RMS of each error coordinate and of ||e_p||_2.
TABLE1 = {
    'e1': (0.0101, 0.0497, 0.0523, 0.0266),
    'e2': (0.0101, 0.0188, 0.0517, 0.0266),
    'e3': (0.0051, 0.0834, 0.0540, 0.0133),
    'e4': (0.0202, 0.1013, 0.0642, 0.0531),
    'e5': (0.0202, 0.2127, 0.0642, 0.0531),
    'e6': (0.0101, 0.0722, 0.0321, 0.0266),
    'norm': (0.0339, 0.2655, 0.1326, 0.0891),
}
