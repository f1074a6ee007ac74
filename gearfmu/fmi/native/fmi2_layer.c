/*
 * gearfmu native FMU: the FMI 2.0 face of the generic layer, the fmi2* co-simulation
 * functions over the core (layer.c, state.c; layer.h describes what they share).
 */
#include "layer.h"

#define FMI2_INSTANCE(comp, c) CHECK_INSTANCE(comp, c)

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    FMI2_INSTANCE(comp, c);
    return gf_set_debug_logging(c, loggingOn, nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; /* the native FMUs need no resources */
    (void)visible;
    if (!functions) return NULL;
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError",
                              MODEL_IDENTIFIER ": only co-simulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "",
                              fmi2Error, "logStatusError",
                              MODEL_IDENTIFIER ": wrong GUID %s (this binary is %s)",
                              fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    return gf_new_instance(&GF_FACE2, instanceName, loggingOn, functions);
}

void fmi2FreeInstance(fmi2Component comp) { gf_free_instance(checked(comp)); }

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FMI2_INSTANCE(comp, c);
    (void)toleranceDefined; (void)tolerance;
    return gf_setup_experiment(c, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    FMI2_INSTANCE(comp, c);
    return gf_enter_initialization(c, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    FMI2_INSTANCE(comp, c);
    return gf_exit_initialization(c, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    FMI2_INSTANCE(comp, c);
    return gf_terminate(c);
}

fmi2Status fmi2Reset(fmi2Component comp) {
    FMI2_INSTANCE(comp, c);
    return gf_reset(c);
}

/* ------------------------------------------------------------------ get / set */
#define GETSET(Name, T, CT)                                                                 \
    fmi2Status fmi2Get##Name(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, \
                             CT value[]) {                                                  \
        FMI2_INSTANCE(comp, c);                                                             \
        return gf_get(c, T, vr, nvr, value);                                                \
    }                                                                                       \
    fmi2Status fmi2Set##Name(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, \
                             const CT value[]) {                                            \
        FMI2_INSTANCE(comp, c);                                                             \
        return gf_set(c, T, vr, nvr, value);                                                \
    }
GETSET(Real, T_REAL, fmi2Real)
GETSET(Integer, T_INTEGER, fmi2Integer)
GETSET(Boolean, T_BOOLEAN, fmi2Boolean)

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    FMI2_INSTANCE(comp, c);
    return gf_get_string(c, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    FMI2_INSTANCE(comp, c);
    (void)value;
    return gf_set_string(c, vr, nvr);
}

/* ------------------------------------------------------------------ co-simulation */
fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    FMI2_INSTANCE(comp, c);
    (void)noSetFMUStatePriorToCurrentPoint;
    return gf_do_step(c, t, h);
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    FMI2_INSTANCE(comp, c);
    log_msg(c, fmi2Error, "fmi2CancelStep: doStep is synchronous in this FMU");
    return fmi2Error;
}

/* Input derivatives (FMI 2.0 section 4.2.1; FMI 3.0 has none): first order, into the
 * work-array slot of each interpolating input (VAR_DU_SLOT); all or nothing, in step mode,
 * as fmi2SetReal checks. The core's step integrates them (layer.c). */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    static const char fn[] = "fmi2SetRealInputDerivatives refused";
    char val[40];
    size_t k;
    int bad = 0;
    FMI2_INSTANCE(comp, c);
    if (nvr && (!vr || !order || !value)) return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        int v = (int)vr[k];
        if (vr[k] >= NV || VAR_DU_SLOT[v] < 0)
            log_msg(c, fmi2Error, "%s: no Real input with value reference %u that interpolates"
                    " (canInterpolateInputs)", fn, vr[k]), bad = 1;
        else if (c->mode != M_STEP)
            log_msg(c, fmi2Error, "%s: input derivatives can only be set in step mode, not in "
                    "%s", fn, GF_MODE_NAME[c->mode]), bad = 1;
        else if (order[k] != 1)
            log_msg(c, fmi2Error, "%s: order %d of input '%s': only first derivatives (order 1)",
                    fn, (int)order[k], VAR_NAME[v]), bad = 1;
        else if (!isfinite(value[k]))
            py_repr(value[k], val, sizeof val),
            log_msg(c, fmi2Error, "%s: derivative of input '%s' = %s is not finite", fn,
                    VAR_NAME[v], val), bad = 1;
    }
    if (bad) return fmi2Error;
    for (k = 0; k < nvr; ++k) c->w[VAR_DU_SLOT[vr[k]]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    FMI2_INSTANCE(comp, c);
    return gf_output_derivatives(c, "fmi2GetRealOutputDerivatives", vr, nvr, order, value);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    FMI2_INSTANCE(comp, c);
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    log_msg(c, fmi2Error, "fmi2GetDirectionalDerivative: not provided by this FMU");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    FMI2_INSTANCE(comp, c);
    (void)s; (void)value;
    log_msg(c, fmi2Error, "fmi2GetStatus: doStep is synchronous in this FMU");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    FMI2_INSTANCE(comp, c);
    if (s == fmi2LastSuccessfulTime && value) { *value = c->time; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    FMI2_INSTANCE(comp, c);
    (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    FMI2_INSTANCE(comp, c);
    if (s == fmi2Terminated && value) { *value = fmi2False; return fmi2OK; }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    FMI2_INSTANCE(comp, c);
    (void)s; (void)value;
    return fmi2Discard;
}

/* ------------------------------------------------------------------ FMU state (state.c) */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    FMI2_INSTANCE(comp, c);
    return gf_get_state(c, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    FMI2_INSTANCE(comp, c);
    return gf_set_state(c, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    FMI2_INSTANCE(comp, c);
    return gf_free_state(c, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    FMI2_INSTANCE(comp, c);
    return gf_serialized_size(c, FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte out[],
                                 size_t size) {
    FMI2_INSTANCE(comp, c);
    return gf_serialize(c, FMUstate, (unsigned char *)out, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    FMI2_INSTANCE(comp, c);
    return gf_deserialize(c, (const unsigned char *)serializedState, size, FMUstate);
}
