/* hand.h -- hand-written C references for benchmarks/bench_c.py (not generated).
 *
 * Same argument layout as the generated kernels: the flat parameter vector
 * p = [l(NQ), m(NQ), lc(NQ), I(NQ), g] (link lengths, masses, centres of mass, inertias
 * about the centre of mass, gravity along -y), q_i relative joint angles.  double only.
 */
#ifndef BENCH_HAND_H
#define BENCH_HAND_H

/* hand_ctrl2.c: the 2-link controller step, switching reading 'lyapunov' (closed form).
 *   e = q - q_ref, ed = qd - qd_ref, a = qdd_ref - Kv ed - Kp e - z
 *   tau    = sat(H0(q) a + C(q, qd) qd + G0(q), tau_max)
 *   tau_sw = -H0(q) z
 *   s      = (qdd - qdd_ref) + Kv ed + Kp e       (measured qdd)
 *   z_next = clamp(z + dt z', z_max), z' = sgn(s) W, all 0 while a joint saturates if freeze is
 *            1 (the clip also holds a joint at its bound pushing outwards there)
 * ref = [q_ref(2), qd_ref(2), qdd_ref(2)]; tau_max = +inf disables the limit, z_max = +inf the
 * bound.  z_max and freeze act only where the library measured against compiled them in
 * (hand_ctrl2.c reads its SMC2_HAS_Z_MAX, SMC2_HAS_FREEZE): like for like. */
void hand_ctrl2_step(const double q[2], const double qd[2], const double qdd[2],
                     const double ref[6], const double z[2], double dt, const double p[9],
                     const double kp[2], const double kv[2], const double w[2],
                     const double tau_max[2], const double z_max[2], double freeze,
                     double tau[2], double z_next[2], double s[2], double tau_sw[2]);

/* The same with the checks a shipped step needs: inputs finite and dt > 0 before, outputs
 * finite after; 0 on success, 1 on an error. */
int hand_ctrl2_step_checked(const double q[2], const double qd[2], const double qdd[2],
                            const double ref[6], const double z[2], double dt, const double p[9],
                            const double kp[2], const double kv[2], const double w[2],
                            const double tau_max[2], const double z_max[2], double freeze,
                            double tau[2], double z_next[2], double s[2], double tau_sw[2]);

/* hand_rnea.c (compiled with -DNQ=n): recursive Newton-Euler of the planar n-link chain,
 * tau = H(q) v + M(q, qd) qd + G(q), O(n). */
void hand_rnea(const double *q, const double *qd, const double *v, const double *p, double *tau);

#endif /* BENCH_HAND_H */
