"""The binary collision: the restitution applied to a touching pair, with its rules.

At contact both partners are advanced to the collision time t and the normal component
of their relative velocity is reversed and scaled by eps (paper: eps = |v'_12 . n /
v_12 . n|, main text before Eq. 1); with equal masses each partner gets half the
momentum change, dv = -(1 + eps) (v_12 . n) n / 2, so momentum is conserved exactly in
exact arithmetic.  eps comes from the law (:mod:`.restitution`), then two optional
rules against inelastic collapse (:class:`~.restitution.Regularization`), each compiled
in only when the engine has it (``ti.static``):

* v* rule: eps = 1 below the impact speed ``P_V_STAR``;
* TC model (Luding & McNamara): eps = 1 when either partner collided less than ``P_TC``
  ago; each collision, elastic or not, stamps both partners' ``t_last``.

A pair found touching but receding (round-off) is no collision: nothing changes and the
event counts as stale.
"""

from dataclasses import dataclass

from ..backend import ti
from .restitution import P_TC, below_v_star, restitution
from .state import move_to


@dataclass(frozen=True)
class CollisionRules:
    """What the collision compiles in (``ti.static``): the law's kind (``restitution.CONSTANT``
    or ``VISCOELASTIC``), the v* rule, the TC model, the virial sum, the event log (K > 0)."""

    kind: int
    v_star: bool = False
    tc: bool = False
    virial: bool = False
    log: int = 0  # K: collisions recorded per replica after each restart


@ti.data_oriented
class EventLog:
    """The first K collisions of each replica after each restart: time, pair, post-collision
    velocities (a test aid, written only when K > 0; shapes (R, max(K, 1)))."""

    def __init__(self, trees, replicas: int, k: int, fp):
        kk = max(int(k), 1)
        self.log_t = trees.field(fp, (replicas, kk))
        self.log_v = trees.field(fp, (replicas, kk), n=6)
        self.K = int(k)
        self.log_ij = trees.field(ti.i32, (replicas, kk), n=2)
        self.log_n = trees.field(ti.i32, replicas)

    def read(self):
        """Recorded collisions per replica: list of dicts with t, i, j, v_i, v_j."""
        n = self.log_n.to_numpy()
        t, ij, v = self.log_t.to_numpy(), self.log_ij.to_numpy(), self.log_v.to_numpy()
        return [dict(t=t[r, :n[r]], i=ij[r, :n[r], 0], j=ij[r, :n[r], 1],
                     v_i=v[r, :n[r], :3], v_j=v[r, :n[r], 3:]) for r in range(len(n))]


@ti.func
def impact_restitution(st: ti.template(), rules: ti.template(), r, i, j, t, speed):
    """eps of the impact of i and j at time t with normal speed ``speed`` > 0: the law,
    then the v* rule and the TC model where compiled in (the TC model stamps t_last)."""
    eps = restitution(ti.static(rules.kind), st.law_p, speed)
    if below_v_star(ti.static(rules.v_star), st.law_p, speed):
        eps = 1.0
    if ti.static(rules.tc):  # TC model: elastic within tc of a collision
        tc = st.law_p[P_TC]
        if t - st.t_last[r, i] < tc or t - st.t_last[r, j] < tc:
            eps = 1.0
        st.t_last[r, i] = t
        st.t_last[r, j] = t
    return eps


# Field updates in the event loop are written a = a + b, never a += b: Taichi
# compiles += on a field to an atomic (a locked instruction, a CAS loop for
# floats), which the serial per-replica loop does not need (issue 8).
@ti.func
def collide(st: ti.template(), rules: ti.template(), log: ti.template(), r, i, j, t):
    """Collision of i and j at time t (both moved to t): velocities, counts, virial, log."""
    L = ti.static(st.box_length)
    move_to(st, r, i, t)
    move_to(st, r, j, t)
    dr = st.pos[r, i] - st.pos[r, j]
    if ti.static(st.tiny):
        dr += ti.cast(st.img[r, i] - st.img[r, j] - st.ev_k[r, i], st.fp) * L
    else:
        for d in ti.static(range(3)):  # minimum image; exact since L >= 6a here
            dr[d] -= L * ti.round(dr[d] / L)
    n = dr.normalized()
    vn = (st.vel[r, i] - st.vel[r, j]).dot(n)
    if vn < 0.0:
        eps = impact_restitution(st, rules, r, i, j, t, -vn)
        dv = (-0.5 * (1.0 + eps) * vn) * n
        st.vel[r, i] = st.vel[r, i] + dv
        st.vel[r, j] = st.vel[r, j] - dv
        st.count[r, i] = st.count[r, i] + 1
        st.count[r, j] = st.count[r, j] + 1
        st.n_coll[r] = st.n_coll[r] + 1
        if ti.static(rules.virial):
            st.virial[r] = st.virial[r] + ti.static(st.mass) * dr.dot(dv)
        if ti.static(rules.log > 0):
            k = log.log_n[r]
            if k < ti.static(rules.log):
                log.log_t[r, k] = t
                log.log_ij[r, k] = ti.Vector([i, j])
                vi = st.vel[r, i]
                vj = st.vel[r, j]
                log.log_v[r, k] = ti.Vector([vi[0], vi[1], vi[2], vj[0], vj[1], vj[2]])
                log.log_n[r] = k + 1
    else:  # touching but receding (round-off): no collision, nothing changes
        st.n_stale[r] = st.n_stale[r] + 1
