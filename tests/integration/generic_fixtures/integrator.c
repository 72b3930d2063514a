/* integrator.c: a model written for the tests of the generic master, nothing of the car.
 *
 *     dy/dt = u,   y(0) = y0
 *
 * stepped exactly for an input held over the step: y(t + h) = y(t) + h * u. A model of
 * the project's shared FMI 2.0 glue (cosim/build/fmi_glue/mr_model.h): no FMI symbol here.
 */
#include "mr_variables.h"

typedef struct {
    double y;
} integrator_state;

const size_t mr_model_state_size = sizeof(integrator_state);

mr_status mr_model_instantiate(mr_instance *m, const char *resource_dir) {
    (void)m;
    (void)resource_dir;
    return MR_OK;
}

void mr_model_free(mr_instance *m) { (void)m; }

void mr_model_reset(mr_instance *m) { ((integrator_state *)m->state)->y = m->v[VR_y0]; }

mr_status mr_model_exit_initialization(mr_instance *m) {
    ((integrator_state *)m->state)->y = m->v[VR_y0];
    return MR_OK;
}

mr_status mr_model_do_step(mr_instance *m, double t, double h) {
    (void)t;
    ((integrator_state *)m->state)->y += h * m->v[VR_u];
    return MR_OK;
}

mr_status mr_model_outputs(mr_instance *m) {
    m->v[VR_y] = m->phase == MR_STEPPING || m->phase == MR_TERMINATED
                     ? ((integrator_state *)m->state)->y
                     : m->v[VR_y0];
    return MR_OK;
}
