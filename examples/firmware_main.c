/*
 * A firmware main around the generated controller of the paper's arm (a465_planar).
 *
 * Build with the generated CMake (examples/CMakeLists.txt adds generated/a465_planar),
 * or by hand:
 *
 *   cc -std=c99 -Wall -Wextra -Werror -I generated/a465_planar examples/firmware_main.c \
 *      generated/a465_planar/a465_planar_cso.c generated/a465_planar/a465_planar_controller.c -lm
 *
 * The hooks read_encoders() and write_amplifiers() stand for the board's drivers: here the
 * arm is held still at its start pose, so the output shows the controller pushing toward
 * the moving reference. Every call returns a status; on anything but _OK the loop goes
 * to a safe state and the controller's state stays exactly as it was.
 */
#include <math.h>
#include <stdio.h>

#include "a465_planar_cso.h"

#define JOINTS 3

/* The paper's gains (Section 4), the sample period and the singularity threshold. */
static a465_planar_cso_gains paper_gains(void)
{
    a465_planar_cso_gains g;
    const a465_planar_real lambda[JOINTS] = {19.0, 30.0, 24.0};
    const a465_planar_real k_beta[JOINTS] = {8.0, 14.0, 10.0};
    int i;
    for (i = 0; i < JOINTS; ++i) {
        g.Kp[i] = 8.0;
        g.Lambda_x[i] = lambda[i];
        g.Lambda_z[i] = lambda[i];
        g.K_beta[i] = k_beta[i];
        g.K_gamma[i] = 0.08;
    }
    g.k_d = 30.0;
    g.k = 0.01;
    g.sign_eps = 0.0;           /* the exact sign() of the paper */
    g.sample_period = 0.001;    /* 1 kHz */
    g.min_conditioning = 0.02;  /* refuse a step closer to a singularity */
    return g;
}

/* Board hooks. */
static void read_encoders(a465_planar_real q[JOINTS])
{
    q[0] = 1.5707963267948966;  /* rad: the start pose of the paper's experiment */
    q[1] = -1.5707963267948966;
    q[2] = 0.0;
}

static void write_amplifiers(const a465_planar_real u[JOINTS]) { (void)u; }

static int safe_state(const char *where, a465_planar_cso_status status)
{
    static const a465_planar_real zero[JOINTS] = {0.0, 0.0, 0.0};
    write_amplifiers(zero);
    printf("%s: %s: amplifiers off\n", where, a465_planar_cso_status_text(status));
    return 1;
}

int main(void)
{
    const a465_planar_cso_gains gains = paper_gains();
    const a465_planar_real start[JOINTS] = {0.406, 0.305, 0.0};      /* x = [px, py, phi] */
    const a465_planar_real goal[JOINTS] = {0.456, 0.355, 0.1745};
    a465_planar_cso_quintic traj;
    a465_planar_cso_reference ref;
    a465_planar_cso_state state;
    a465_planar_cso_output out;
    a465_planar_real q[JOINTS], t = 0.0;
    a465_planar_cso_status status;
    unsigned long k;

    status = a465_planar_cso_quintic_init(&traj, start, goal, 15.0);
    if (status == A465_PLANAR_CSO_OK) status = a465_planar_cso_quintic_eval(&traj, 0.0, &ref);
    read_encoders(q);
    if (status == A465_PLANAR_CSO_OK)
        status = a465_planar_cso_init(&state, &gains, q, &ref, A465_PLANAR_CSO_START_DESIRED);
    if (status != A465_PLANAR_CSO_OK) return safe_state("init", status);

    for (k = 0; k < 1000; ++k) {  /* one second of the control interrupt */
        status = a465_planar_cso_time(&state, &gains, 0u, &t);
        if (status == A465_PLANAR_CSO_OK) status = a465_planar_cso_quintic_eval(&traj, t, &ref);
        read_encoders(q);
        if (status == A465_PLANAR_CSO_OK)
            status = a465_planar_cso_step(&state, &gains, q, &ref, &out);
        if (status != A465_PLANAR_CSO_OK) return safe_state("step", status);
        write_amplifiers(out.tau);
    }
    printf("after %lu steps (t = %.3f s): tau = [%.4f, %.4f, %.4f] V, conditioning %.3f\n",
           (unsigned long)state.samples, (double)t, (double)out.tau[0], (double)out.tau[1],
           (double)out.tau[2], (double)out.conditioning);

    /* A broken encoder reading is refused, and the state is left as it was. */
    q[1] = (a465_planar_real)NAN;
    status = a465_planar_cso_step(&state, &gains, q, &ref, &out);
    printf("NaN reading: %s; state still at %lu steps\n", a465_planar_cso_status_text(status),
           (unsigned long)state.samples);
    return status == A465_PLANAR_CSO_OK;  /* 0: the refusal happened, as it must */
}
