/*
 * gearfmu native FMU: the FMI 3.0 face of the generic layer, the fmi3* co-simulation
 * functions over the same core as the FMI 2.0 face (layer.c, state.c; layer.h).
 *
 * FMI 3.0 co-simulation without event mode (hasEventMode="false"): the state machine
 * instantiated -> initialization mode (fmi3EnterInitializationMode takes the experiment:
 * tolerance, start and stop time) -> step mode (fmi3ExitInitializationMode) -> terminated;
 * fmi3Reset goes back to instantiated from any state, a failed call to the error state.
 * Scalars and arrays (the table's elements q[1] .. q[n] are one FMI 3.0 variable q of the
 * value reference of q[1]): nValues counts the values (values_of). The FMU state is the one
 * "GFMUSTAT" format of both faces (docs/fmu-state.md): a state serialized by the FMI 2.0
 * FMU of the same definition and sources (same GUID = instantiationToken) restores here.
 * Model exchange, scheduled execution, clocks and the other types: present (hosts bind
 * every fmi3* function), refusing with fmi3Error and a message.
 */
#include "layer.h"

#define FMI3_INSTANCE(inst, c)             \
    Instance *c = checked(inst);           \
    if (!c || c->face != &GF_FACE3) return fmi3Error

#define NOT_PROVIDED(c, fn) \
    (log_msg(c, fmi2Error, "%s: not provided by this FMU (%s co-simulation, no event mode)", \
             fn, MODEL_IDENTIFIER), fmi3Error)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_set_debug_logging(c, loggingOn, nCategories, categories);
}

INTERNAL void log_before_instance(fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                  const char *msg) {
    if (log) log(env, fmi3Error, "logStatusError", msg);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    char msg[512];
    Instance *c;
    size_t k;
    (void)resourcePath; (void)visible;   /* the native FMUs need no resources */
    if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        snprintf(msg, sizeof msg, "%s: wrong instantiationToken %s (this binary is %s)",
                 MODEL_IDENTIFIER, instantiationToken ? instantiationToken : "(null)", MODEL_GUID);
        log_before_instance(instanceEnvironment, logMessage, msg);
        return NULL;
    }
    if (eventModeUsed) {
        snprintf(msg, sizeof msg, "%s: eventModeUsed = true, but this FMU has no event mode "
                 "(hasEventMode=\"false\")", MODEL_IDENTIFIER);
        log_before_instance(instanceEnvironment, logMessage, msg);
        return NULL;
    }
    for (k = 0; k < nRequiredIntermediateVariables; ++k) {
        unsigned int v = requiredIntermediateVariables ? requiredIntermediateVariables[k] : NV;
        if (v >= NV || !VAR_INTERMEDIATE[v]) {
            snprintf(msg, sizeof msg, "%s: requiredIntermediateVariables[%zu] = %u is not an "
                     "intermediate variable (intermediateUpdate=\"true\" in "
                     "modelDescription.xml)", MODEL_IDENTIFIER, k, v);
            log_before_instance(instanceEnvironment, logMessage, msg);
            return NULL;
        }
    }
    c = gf_new_instance(&GF_FACE3, instanceName, loggingOn, NULL);
    if (!c) return NULL;
    c->env3 = instanceEnvironment;
    c->logger3 = logMessage;
    c->update3 = intermediateUpdate;
    c->early_return_allowed = earlyReturnAllowed ? 1 : 0;
    for (k = 0; k < nRequiredIntermediateVariables; ++k) c->required[requiredIntermediateVariables[k]] = 1;
    c->step_flags = (earlyReturnAllowed ? STEP_EARLY_RETURN : 0) |
                    (intermediateUpdate && N_INTERMEDIATE > 0 ? STEP_SECTIONS : 0);
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    log_before_instance(instanceEnvironment, logMessage,
                        MODEL_IDENTIFIER ": only co-simulation is supported");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    log_before_instance(instanceEnvironment, logMessage,
                        MODEL_IDENTIFIER ": only co-simulation is supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *c = checked(instance);
    if (c && c->face == &GF_FACE3) gf_free_instance(c);
}

/* ------------------------------------------------------------------ initialisation */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    static const char fn[] = "fmi3EnterInitializationMode";
    fmi2Status st;
    FMI3_INSTANCE(instance, c);
    (void)toleranceDefined; (void)tolerance;  /* the FMUs' own rtol/atol parameters rule */
    st = gf_setup_experiment(c, fn, startTime, stopTimeDefined, stopTime);
    if (st != fmi2OK) return (fmi3Status)st;
    return (fmi3Status)gf_enter_initialization(c, fn);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_exit_initialization(c, "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    FMI3_INSTANCE(instance, c);
    return NOT_PROVIDED(c, "fmi3EnterEventMode");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    FMI3_INSTANCE(instance, c);
    log_msg(c, fmi2Error, "fmi3EnterStepMode is not allowed in %s: this FMU has no event mode "
            "(fmi3ExitInitializationMode enters step mode)", GF_MODE_NAME[c->mode]);
    return fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    FMI3_INSTANCE(instance, c);
    if (c->mode != M_STEP) {
        log_msg(c, fmi2Error, "fmi3Terminate is not allowed in %s (only in step mode)",
                GF_MODE_NAME[c->mode]);
        return fmi3Error;
    }
    return (fmi3Status)gf_terminate(c);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_reset(c);
}

/* ------------------------------------------------------------------ get / set */
/* The values of the value references vr (FMI 3.0 section 2.2.6.2): a scalar has one, an
 * array (VAR_NVALUES3) its elements, serialized in order; nValues must be their total. A
 * value reference of an array's later element is no FMI 3.0 variable. On success *list is
 * the value references of the values, one per value (vr itself when all are scalars; else
 * an allocation the caller frees with mem_free) and *n their number. */
INTERNAL int values_of(Instance *c, const char *fn, const fmi3ValueReference vr[], size_t nvr,
                       size_t nValues, const unsigned int **list, size_t *n) {
    size_t k, j, total = 0, arrays = 0;
    unsigned int *own;
    *list = vr, *n = nvr;
    if (nvr && !vr) return 1;                          /* the core refuses it */
    for (k = 0; k < nvr; ++k) {
        unsigned int v = vr[k];
        if (v < NV && VAR_NVALUES3[v] == 0) {
            log_msg(c, fmi2Error, "%s: no variable with value reference %u (it is element "
                    "'%s' of the array '%s', whose value reference is that of its first "
                    "element)", fn, v, VAR_NAME[v], VAR_NAME3[v]);
            return 0;
        }
        total += v < NV ? VAR_NVALUES3[v] : 1;
        arrays += v < NV && VAR_NVALUES3[v] > 1;
    }
    if (total != nValues) {
        char names[512];
        size_t m = 0;
        names[0] = 0;
        for (k = 0; k < nvr && m < sizeof names; ++k)
            if (vr[k] < NV && VAR_NVALUES3[vr[k]] > 1)
                m += (size_t)snprintf(names + m, sizeof names - m, "%s'%s' (%u values)",
                                      m ? ", " : "; arrays: ", VAR_NAME3[vr[k]],
                                      VAR_NVALUES3[vr[k]]);
        log_msg(c, fmi2Error, "%s: nValues = %zu, but the %zu value reference%s hold%s %zu "
                "value%s (an array counts its elements)%s", fn, nValues, nvr,
                nvr == 1 ? "" : "s", nvr == 1 ? "s" : "", total, total == 1 ? "" : "s", names);
        return 0;
    }
    if (!arrays) return 1;
    own = (unsigned int *)mem_alloc(c, NULL, total * sizeof *own);
    if (!own) {
        log_msg(c, fmi2Error, "%s: out of memory", fn);
        return 0;
    }
    for (k = 0, j = 0; k < nvr; ++k) {
        unsigned int v = vr[k], e, size = v < NV ? VAR_NVALUES3[v] : 1;
        for (e = 0; e < size; ++e) own[j++] = v + e;
    }
    *list = own, *n = total;
    return 1;
}

/* An array that may not be set now: refused with its name (the core would name each
 * element). */
INTERNAL int array_not_settable(Instance *c, const char *fn, const fmi3ValueReference vr[],
                                size_t nvr) {
    size_t k;
    for (k = 0; vr && k < nvr; ++k) {
        unsigned int v = vr[k];
        if (v < NV && VAR_NVALUES3[v] > 1 && (c->mode > M_STEP || !VAR_SETTABLE[c->mode][v])) {
            log_msg(c, fmi2Error, "%s refused: %s '%s' (an array of %u values) cannot be set "
                    "in %s", fn, VAR_CAUSALITY[v], VAR_NAME3[v], VAR_NVALUES3[v],
                    GF_MODE_NAME[c->mode]);
            return 1;
        }
    }
    return 0;
}

#define GETSET(Name, T, CT)                                                                    \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             CT values[], size_t nValues) {                                    \
        const unsigned int *list;                                                              \
        size_t n;                                                                              \
        fmi2Status st;                                                                         \
        FMI3_INSTANCE(instance, c);                                                            \
        if (!values_of(c, "fmi3Get" #Name, vr, nvr, nValues, &list, &n)) return fmi3Error;     \
        st = gf_get(c, T, list, n, values);                                                    \
        if (list != vr) mem_free(c, (void *)list);                                             \
        return (fmi3Status)st;                                                                 \
    }                                                                                          \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const CT values[], size_t nValues) {                              \
        const unsigned int *list;                                                              \
        size_t n;                                                                              \
        fmi2Status st;                                                                         \
        FMI3_INSTANCE(instance, c);                                                            \
        if (!values_of(c, "fmi3Set" #Name, vr, nvr, nValues, &list, &n)) return fmi3Error;     \
        if (list != vr && array_not_settable(c, "fmi3Set" #Name, vr, nvr)) {                   \
            mem_free(c, (void *)list);                                                         \
            return fmi3Error;                                                                  \
        }                                                                                      \
        st = gf_set(c, T, list, n, values);                                                    \
        if (list != vr) mem_free(c, (void *)list);                                             \
        return (fmi3Status)st;                                                                 \
    }
GETSET(Float64, T_REAL, fmi3Float64)
GETSET(Int32, T_INTEGER, fmi3Int32)
GETSET(Boolean, T_BOOLEAN, fmi3Boolean)

/* types these FMUs have no variables of */
INTERNAL fmi3Status no_variables(Instance *c, const char *fn, const fmi3ValueReference vr[],
                                 size_t nvr) {
    size_t k;
    for (k = 0; k < nvr; ++k)
        log_msg(c, fmi2Error, "%s: no variable of this type with value reference %u", fn,
                vr ? vr[k] : 0);
    return nvr ? fmi3Error : fmi3OK;
}

#define NO_GETSET(Name, CT)                                                                    \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             CT values[], size_t nValues) {                                    \
        FMI3_INSTANCE(instance, c);                                                            \
        (void)values; (void)nValues;                                                           \
        return no_variables(c, "fmi3Get" #Name, vr, nvr);                                      \
    }                                                                                          \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const CT values[], size_t nValues) {                              \
        FMI3_INSTANCE(instance, c);                                                            \
        (void)values; (void)nValues;                                                           \
        return no_variables(c, "fmi3Set" #Name, vr, nvr);                                      \
    }
NO_GETSET(Float32, fmi3Float32)
NO_GETSET(Int8, fmi3Int8)
NO_GETSET(UInt8, fmi3UInt8)
NO_GETSET(Int16, fmi3Int16)
NO_GETSET(UInt16, fmi3UInt16)
NO_GETSET(UInt32, fmi3UInt32)
NO_GETSET(Int64, fmi3Int64)
NO_GETSET(UInt64, fmi3UInt64)
NO_GETSET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    FMI3_INSTANCE(instance, c);
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(c, "fmi3GetBinary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    FMI3_INSTANCE(instance, c);
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(c, "fmi3SetBinary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    FMI3_INSTANCE(instance, c);
    (void)values;
    return no_variables(c, "fmi3GetClock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    FMI3_INSTANCE(instance, c);
    (void)values;
    return no_variables(c, "fmi3SetClock", vr, nvr);
}

/* ------------------------------------------------------------------ co-simulation */
/* Intermediate update at the section crossings of the step just taken (t, h): the host's
 * callback once per crossing, in time order, intermediateUpdateTime = the crossing's time,
 * the intermediate variables (VAR_INTERMEDIATE: the section outputs) showing that crossing.
 * The crossings before the last are replayed: the step kernel again from the step's
 * snapshot (r_save, iv_save, w_save) with STEP_SECTIONS and info[2] = j, the same
 * integration bit for bit, only its section outputs taken. No early return on request
 * (canReturnEarly = false: the step is already taken). */
INTERNAL void section_updates(Instance *c, double t, double h) {
#if HAS_STEP
    int j, v, m = c->n_crossings;
    double *r = (double *)mem_alloc(c, NULL, 2 * sizeof c->r + sizeof c->w);
    int32_t *iv = (int32_t *)mem_alloc(c, NULL, 2 * sizeof c->iv);
    double *final_r = r + NV, *w = r + 2 * NV, info[NINFO];
    int32_t *final_iv = iv + NV;
    fmi3Boolean requested = false;
    fmi3Float64 when = t + h;
    if (!r || !iv) {
        mem_free(c, r), mem_free(c, iv);
        log_msg(c, fmi2Warning, "fmi3DoStep: out of memory for the intermediate updates");
        return;
    }
    memcpy(final_r, c->r, sizeof c->r);
    memcpy(final_iv, c->iv, sizeof c->iv);
    for (j = 1; j <= m; ++j) {
        double tj = c->t_crossing;
        if (j < m) {
            int st;
            memcpy(r, c->r_save, sizeof c->r), memcpy(iv, c->iv_save, sizeof c->iv);
            memcpy(w, c->w_save, sizeof c->w);
            memset(info, 0, sizeof info);
            info[1] = c->step_flags;
            info[2] = j;
            gf_take_python_error();
            st = KERNEL_STEP(r, iv, w, t, h, info);
            if (gf_take_python_error() || !(st == 0 || st == KERNEL_EARLY) ||
                (int)info[14] != m) {
                log_msg(c, fmi2Warning, "fmi3DoStep: the replay for section crossing %d of %d "
                        "failed: no intermediate update for it", j, m);
                continue;
            }
            tj = info[15];
            for (v = 0; v < NV; ++v)
                if (VAR_INTERMEDIATE[v]) c->r[v] = r[v], c->iv[v] = iv[v];
        } else {
            memcpy(c->r, final_r, sizeof c->r), memcpy(c->iv, final_iv, sizeof c->iv);
        }
        c->in_update = 1;
        c->update_time = tj;
        c->update3(c->env3, tj, false, true, true, false, &requested, &when);
        c->in_update = 0;
    }
    memcpy(c->r, final_r, sizeof c->r), memcpy(c->iv, final_iv, sizeof c->iv);
    mem_free(c, r), mem_free(c, iv);
#else
    (void)c; (void)t; (void)h;
#endif
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi2Status st;
    FMI3_INSTANCE(instance, c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        log_msg(c, fmi2Error, "fmi3DoStep: eventHandlingNeeded, terminateSimulation, "
                "earlyReturn and lastSuccessfulTime must not be NULL");
        return fmi3Error;
    }
    st = gf_do_step(c, currentCommunicationPoint, communicationStepSize);
    if (st == fmi2OK && c->update3 && c->n_crossings > 0)
        section_updates(c, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    /* early return (earlyReturnAllowed only): the step stopped at an event of the model,
     * the FMU is at its time; the next doStep may start there */
    *earlyReturn = st == fmi2OK && c->returned_early ? true : false;
    *lastSuccessfulTime = c->time;   /* t + h or the event after a step, t after a discard */
    return (fmi3Status)st;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    static const char fn[] = "fmi3GetOutputDerivatives";
    const unsigned int *list;
    size_t n;
    FMI3_INSTANCE(instance, c);
    if (!values_of(c, fn, vr, nvr, nValues, &list, &n)) return fmi3Error;
    if (list != vr) {                  /* no array has output derivatives (VAR_HAS_DY) */
        mem_free(c, (void *)list);
        log_msg(c, fmi2Error, "%s: an array variable has no output derivatives", fn);
        return fmi3Error;
    }
    return (fmi3Status)gf_output_derivatives(c, fn, vr, nvr, orders, values);
}

/* ------------------------------------------------------------------ FMU state (state.c) */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_get_state(c, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_set_state(c, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_free_state(c, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_serialized_size(c, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_serialize(c, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    FMI3_INSTANCE(instance, c);
    return (fmi3Status)gf_deserialize(c, serializedState, size, FMUState);
}

/* ------------------------------------------------------------------ not provided */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    FMI3_INSTANCE(instance, c);
    (void)valueReference; (void)nDependencies;
    return NOT_PROVIDED(c, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    FMI3_INSTANCE(instance, c);
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return NOT_PROVIDED(c, "fmi3GetVariableDependencies");
}

#define DERIVATIVE(Name)                                                                     \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference unknowns[],     \
                             size_t nUnknowns, const fmi3ValueReference knowns[],            \
                             size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,         \
                             fmi3Float64 sensitivity[], size_t nSensitivity) {               \
        FMI3_INSTANCE(instance, c);                                                          \
        (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed;            \
        (void)nSeed; (void)sensitivity; (void)nSensitivity;                                  \
        return NOT_PROVIDED(c, "fmi3Get" #Name);                                             \
    }
DERIVATIVE(DirectionalDerivative)
DERIVATIVE(AdjointDerivative)

#define NO_ARGS(Name)                                  \
    fmi3Status fmi3##Name(fmi3Instance instance) {     \
        FMI3_INSTANCE(instance, c);                    \
        return NOT_PROVIDED(c, "fmi3" #Name);          \
    }
NO_ARGS(EnterConfigurationMode)
NO_ARGS(ExitConfigurationMode)
NO_ARGS(EvaluateDiscreteStates)
NO_ARGS(EnterContinuousTimeMode)

#define CLOCK_GET(Name, ...)                                                                   \
    fmi3Status fmi3##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,    \
                          __VA_ARGS__) {                                                       \
        FMI3_INSTANCE(instance, c);                                                            \
        (void)vr; (void)nvr;                                                                   \
        return NOT_PROVIDED(c, "fmi3" #Name);                                                  \
    }
CLOCK_GET(GetIntervalDecimal, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
CLOCK_GET(GetIntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
          fmi3IntervalQualifier qualifiers[])
CLOCK_GET(GetShiftDecimal, fmi3Float64 shifts[])
CLOCK_GET(GetShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
CLOCK_GET(SetIntervalDecimal, const fmi3Float64 intervals[])
CLOCK_GET(SetIntervalFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
CLOCK_GET(SetShiftDecimal, const fmi3Float64 shifts[])
CLOCK_GET(SetShiftFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    FMI3_INSTANCE(instance, c);
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    return NOT_PROVIDED(c, "fmi3UpdateDiscreteStates");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    FMI3_INSTANCE(instance, c);
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return NOT_PROVIDED(c, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    FMI3_INSTANCE(instance, c);
    (void)time;
    return NOT_PROVIDED(c, "fmi3SetTime");
}

#define CONTINUOUS(Name, CT)                                                       \
    fmi3Status fmi3##Name(fmi3Instance instance, CT values[], size_t n) {          \
        FMI3_INSTANCE(instance, c);                                                \
        (void)values; (void)n;                                                     \
        return NOT_PROVIDED(c, "fmi3" #Name);                                      \
    }
CONTINUOUS(SetContinuousStates, const fmi3Float64)
CONTINUOUS(GetContinuousStateDerivatives, fmi3Float64)
CONTINUOUS(GetEventIndicators, fmi3Float64)
CONTINUOUS(GetContinuousStates, fmi3Float64)
CONTINUOUS(GetNominalsOfContinuousStates, fmi3Float64)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    FMI3_INSTANCE(instance, c);
    (void)n;
    return NOT_PROVIDED(c, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    FMI3_INSTANCE(instance, c);
    (void)n;
    return NOT_PROVIDED(c, "fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    FMI3_INSTANCE(instance, c);
    (void)clockReference; (void)activationTime;
    return NOT_PROVIDED(c, "fmi3ActivateModelPartition");
}
