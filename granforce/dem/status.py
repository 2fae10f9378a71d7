"""Outcome codes shared by the numba relaxers and the Python API."""

CONVERGED = 0
MAX_STEPS = 1
NON_FINITE = 2
CAPACITY = 3
SADDLE = 4
STALLED = 5
NEED_REBUILD = 9  # internal: the candidate list no longer covers the contacts
NEED_WIDER = 10   # internal: a particle below the top row touches the wall; widen the band
AT_REFERENCE = 11  # internal: a probe's Newton is on the state it is compared with

REASONS = {
    CONVERGED: "converged",
    MAX_STEPS: "iteration cap reached before the force tolerance",
    NON_FINITE: "non-finite positions or forces (a blow-up)",
    CAPACITY: "candidate contact list overflowed (particles overlap far more than a contact)",
    SADDLE: "converged on a saddle point (Hessian not positive definite)",
    STALLED: "Newton iteration stalled (no descent step found)",
}


class HasStatus:
    """What a solve's status code says of it, for any result that holds one (``status``)."""

    @property
    def converged(self) -> bool:
        return self.status == CONVERGED

    @property
    def reason(self) -> str:
        return REASONS.get(self.status, f"status {self.status}")
