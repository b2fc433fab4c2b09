/* The Fossen hull forces of smasv_mj.sim.forces as a native mjcb_control callback.

   A transcription of HydroForces.apply, ScalarHull.net_force and ScalarHull.thrust_rate,
   operation for operation in the same order, so that compiled without floating-point
   contraction (-ffp-contract=off, no -ffast-math) it gives bit-identical forces: IEEE double
   arithmetic evaluated as Python evaluates it, and the same libm atan2/sin/cos/sqrt that
   Python's math module calls. tests/test_hydro_kernel.py holds the two backends equal bit for
   bit over 10,000 physics steps.

   Models are registered in a small table (model pointer -> hulls); the callback acts only on
   a registered model and hands any other one to the previously installed C callback. It only
   reads and writes mjData arrays, so it needs MuJoCo's headers but not its library. */

#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include <mujoco/mujoco.h>

/* Bump with any change of the layout below: Python checks it against its own mirror. */
#define SMASV_HYDRO_ABI 1

typedef struct {
  /* ScalarHull coefficients (names as there). */
  double m, xg, Xud, Yvd, Yrd, Xu, Yv, Yr, Nv, Nr;
  double Xuu, Yvv, Yrv, Yvr, Yrr, Nvv, Nrv, Nvr, Nrr;
  double one_minus_w, slip_per_thrust, kappa, eps, eta, gamma, lR, fn0, kx, ky, kn;
  double K[9]; /* M_RB M^-1, row major */
  double thrust, res_a, res_b, res_u0, thrust_max, speed_gain, thrust_tau;
  /* Steering gear. */
  double max_rudder, rudder_tau, rudder_rate;
  /* Hydrostatics. */
  double z0, k_z, c_z, k_roll, c_roll, k_pitch, c_pitch;
  /* Addresses in mjData. */
  int32_t qpos, dof, act, ctrl_cmd, ctrl_rate, act_thrust, ctrl_speed, ctrl_thrust, body, pad;
} smasv_hull;

typedef struct {
  const mjModel *model; /* NULL: free slot */
  const smasv_hull *hulls;
  int32_t *touched; /* per hull: set to 1 when the hull is in a contact at a physics step */
  int32_t nhull;
  double g_z;
} smasv_slot;

#define SMASV_NSLOT 256
static smasv_slot table[SMASV_NSLOT];
static int nused; /* slots [0, nused) may be taken */
static mjfGeneric previous;

int smasv_hydro_abi(void) { return SMASV_HYDRO_ABI; }
int smasv_hydro_hull_size(void) { return (int)sizeof(smasv_hull); }
int smasv_hydro_nslot(void) { return SMASV_NSLOT; }

/* Register (or re-point) `model`'s hulls. Returns the slot, or -1 when the table is full. */
int smasv_hydro_bind(const mjModel *model, const smasv_hull *hulls, int32_t nhull, double g_z,
                     int32_t *touched) {
  int free_slot = -1;
  for (int s = 0; s < nused; s++) {
    if (table[s].model == model) {
      free_slot = s;
      break;
    }
    if (table[s].model == NULL && free_slot < 0) free_slot = s;
  }
  if (free_slot < 0) {
    if (nused == SMASV_NSLOT) return -1;
    free_slot = nused++;
  }
  smasv_slot *t = &table[free_slot];
  t->model = NULL;
  t->hulls = hulls;
  t->touched = touched;
  t->nhull = nhull;
  t->g_z = g_z;
  t->model = model;
  return free_slot;
}

/* Forget `model` if it is still registered with `hulls` (a later bind may have re-pointed
   it to another hull table: that registration stays). */
void smasv_hydro_unbind(const mjModel *model, const smasv_hull *hulls) {
  for (int s = 0; s < nused; s++) {
    if (table[s].model == model && table[s].hulls == hulls) table[s].model = NULL;
  }
  while (nused > 0 && table[nused - 1].model == NULL) nused--;
}

int smasv_hydro_registered(void) {
  int n = 0;
  for (int s = 0; s < nused; s++) n += table[s].model != NULL;
  return n;
}

/* The C callback that gets models this kernel does not know (NULL: none). */
void smasv_hydro_set_previous(mjfGeneric fn) { previous = fn; }
mjfGeneric smasv_hydro_get_previous(void) { return previous; }

static double thrust_rate(const smasv_hull *h, double u, double thrust, double speed_cmd) {
  double demand = 0.0;
  if (!(speed_cmd <= 0.0))
    demand = h->thrust * (speed_cmd * (h->res_a + h->res_b * speed_cmd)) / h->res_u0;
  if (h->speed_gain != 0.0) demand += h->speed_gain * (speed_cmd - u);
  if (demand > h->thrust_max)
    demand = h->thrust_max;
  else if (demand < 0.0)
    demand = 0.0;
  return (demand - thrust) / h->thrust_tau;
}

static void net_force(const smasv_hull *h, double u, double v, double r, double delta,
                      double thrust, double *oX, double *oY, double *oN) {
  const double m = h->m, xg = h->xg;
  double up = h->one_minus_w * u;
  if (up < 0.0) up = 0.0;
  const double slip = h->slip_per_thrust * thrust;
  const double wash = up + h->kappa * (sqrt(up * up + slip) - up);
  const double ur = h->eps * sqrt(h->eta * wash * wash + (1.0 - h->eta) * up * up);
  const double vr = -h->gamma * (v + h->lR * r);
  const double fn = h->fn0 * (ur * ur + vr * vr) * sin(delta - atan2(vr, ur));
  const double cd = cos(delta), sd = sin(delta);
  double X = thrust + h->kx * fn * sd;
  double Y = h->ky * fn * cd;
  double N = h->kn * fn * cd;
  const double a = h->Yvd * v + h->Yrd * r;
  const double b = h->Xud * u;
  X -= -m * (xg * r + v) * r + a * r;
  Y -= m * u * r - b * r;
  N -= m * (xg * r + v) * u - m * u * v - a * u + b * v;
  const double au = fabs(u), av = fabs(v), ar = fabs(r);
  X += (h->Xu + h->Xuu * au) * u;
  Y += (h->Yv + h->Yvv * av + h->Yrv * ar) * v + (h->Yr + h->Yvr * av + h->Yrr * ar) * r;
  N += (h->Nv + h->Nvv * av + h->Nrv * ar) * v + (h->Nr + h->Nvr * av + h->Nrr * ar) * r;
  *oX = X;
  *oY = Y;
  *oN = N;
}

static void apply(const smasv_slot *t, const mjModel *model, mjData *d) {
  const mjtNum *qpos = d->qpos, *qvel = d->qvel, *act = d->act;
  mjtNum *ctrl = d->ctrl, *qfrc = d->qfrc_applied;
  const double g_z = t->g_z;
  for (int k = 0; k < t->nhull; k++) {
    const smasv_hull *h = &t->hulls[k];
    const int i = h->qpos, j = h->dof;
    const double w = qpos[i + 3], x = qpos[i + 4], y = qpos[i + 5], z = qpos[i + 6];
    const double yaw = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    const double c = cos(yaw), s = sin(yaw);
    const double vx = qvel[j], vy = qvel[j + 1];
    const double u = c * vx + s * vy;
    const double v = s * vx - c * vy;
    const double r = -qvel[j + 5];
    /* Steering gear: rate-limited follow-up; MuJoCo integrates act and clamps it. */
    const double delta = act[h->act];
    double cmd = ctrl[h->ctrl_cmd];
    const double lim = h->max_rudder;
    cmd = cmd > lim ? lim : (cmd < -lim ? -lim : cmd);
    const double rate = (cmd - delta) / h->rudder_tau;
    const double rmax = h->rudder_rate;
    ctrl[h->ctrl_rate] = rate > rmax ? rmax : (rate < -rmax ? -rmax : rate);
    /* Propulsion: speed controller + engine; MuJoCo integrates the thrust in act. */
    const double thrust = act[h->act_thrust];
    ctrl[h->ctrl_thrust] = thrust_rate(h, u, thrust, ctrl[h->ctrl_speed]);
    /* Fossen: tau_RB = M_RB M^-1 f + C_RB nu. */
    double fx, fy, fn;
    net_force(h, u, v, r, delta, thrust, &fx, &fy, &fn);
    const double *K = h->K;
    const double m = h->m, xg = h->xg;
    const double X = K[0] * fx + K[1] * fy + K[2] * fn - m * (xg * r + v) * r;
    const double Y = K[3] * fx + K[4] * fy + K[5] * fn + m * u * r;
    const double N = K[6] * fx + K[7] * fy + K[8] * fn + m * xg * u * r;
    qfrc[j] = c * X + s * Y;
    qfrc[j + 1] = s * X - c * Y;
    qfrc[j + 2] = -m * g_z - h->k_z * (qpos[i + 2] - h->z0) - h->c_z * qvel[j + 2];
    const double nrm = sqrt(w * w + z * z);
    double cw = 1.0, sz = 0.0;
    if (nrm > 0.0) {
      cw = w / nrm;
      sz = z / nrm;
    }
    const double roll = 2.0 * (cw * x + sz * y);
    const double pitch = 2.0 * (cw * y - sz * x);
    qfrc[j + 3] = -h->k_roll * roll - h->c_roll * qvel[j + 3];
    qfrc[j + 4] = -h->k_pitch * pitch - h->c_pitch * qvel[j + 4];
    qfrc[j + 5] = -N;
  }
  /* The contacts here are those of the state this physics step started from (mj_step runs
     collision before the control callback and does not rerun it after integrating). */
  const int ncon = d->ncon;
  for (int c = 0; c < ncon; c++) {
    const int g1 = d->contact[c].geom[0], g2 = d->contact[c].geom[1];
    const int b1 = g1 >= 0 ? model->geom_bodyid[g1] : -1;
    const int b2 = g2 >= 0 ? model->geom_bodyid[g2] : -1;
    for (int k = 0; k < t->nhull; k++) {
      const int b = t->hulls[k].body;
      if (b == b1 || b == b2) t->touched[k] = 1;
    }
  }
}

void smasv_hydro_control(const mjModel *m, mjData *d) {
  for (int s = 0; s < nused; s++) {
    if (table[s].model == m) {
      apply(&table[s], m, d);
      return;
    }
  }
  if (previous) previous(m, d);
}
