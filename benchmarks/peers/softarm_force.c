/* The SoftArm's joint torques for MuJoCo, as a passive-force callback (mjcb_passive).

   The same law as the exudyn plant's symbolic user function
   (plants/src/handeye_plants/softarm/model.py, ArmModel._symbolic_force), term for term:
   per tube the force scale F = p·D² follows the valve path of one control period,
   F(s) = F_target + ΔF·exp(min((t_ramp − s)/τ, 0)) + R·min(s − t_ramp, 0), the tension is
   F·(a·w² − b) with w = 1 − ε clipped, and the joint torque is
   τ = r·(T1 − T2) − d·ω − k_stop·(end-stop penetration).
   Python writes the globals below once per control period (ctypes); MuJoCo calls the
   function at every integrator stage without entering Python. */
#include <math.h>
#include <mujoco/mujoco.h>

#define MAX_JOINTS 5

int n_joints;
double ratio[MAX_JOINTS];      /* r / L0 [1/m · m] */
double radius[MAX_JOINTS];     /* sprocket radius r [m] */
double limit[MAX_JOINTS];      /* end-stop angle [rad] */
double damping[MAX_JOINTS];    /* [N·m·s/rad] */
double stop_k[MAX_JOINTS];     /* end-stop stiffness [N·m/rad] */
double law[4];                 /* a, b, w_low, w_mid */
double t0;                     /* start of the control period [s] */
double inv_tau;                /* 1 / valve time constant [1/s] */
double inputs[2 * MAX_JOINTS * 4]; /* per tube: F_target, ΔF, t_ramp, R */

static double tension(const double* u, double s, double w) {
  double scale = u[0] + u[1] * exp(fmin((u[2] - s) * inv_tau, 0.0)) + u[3] * fmin(s - u[2], 0.0);
  w = fmin(fmax(w, law[2]), 1.0);
  return scale * (law[0] * w * w - law[1]);
}

void softarm_passive(const mjModel* m, mjData* d) {
  (void)m;
  double s = d->time - t0;
  for (int i = 0; i < n_joints; i++) {
    double q = d->qpos[i];
    double x = ratio[i] * q;
    double t1 = tension(inputs + 8 * i, s, law[3] - x);
    double t2 = tension(inputs + 8 * i + 4, s, law[3] + x);
    double stop = fmax(q - limit[i], 0.0) + fmin(q + limit[i], 0.0);
    d->qfrc_passive[i] += radius[i] * (t1 - t2) - damping[i] * d->qvel[i] - stop_k[i] * stop;
  }
}
