/* The fmi2Get / fmi2Set functions of the C test FMUs, written once.
 *
 * Each expands to one FMI function over the instance's value arrays, value references checked
 * before anything is read or written. The including source defines first:
 *
 *   FMU_INSTANCE       its instance struct type (the functions name the instance `s`);
 *   FMU_BAD_VR(s, r)   a statement for an out-of-range value reference `r` (a log message, or
 *                      nothing); the function then returns fmi2Error;
 *   FMU_NONE(s, what)  the same for a call with values of a type the FMU has none of.
 *
 * and then writes, per function (inside the functions: `s`, `vr`, `n`, `v`, and `k` the index
 * of the value in the loops):
 *
 *   FMU_GETTER(fmi2GetReal, fmi2Real, NR, before, load)        before;  for k: load
 *   FMU_SETTER(fmi2SetReal, fmi2Real, NR, store, after)        for k: store;  after
 *   FMU_NO_VALUES(fmi2SetString, const fmi2String, "String")   refuses n > 0
 *
 * `before` and `after` are statements (`;` for none), `load` and `store` statements using
 * `s->...[vr[k]]` and `v[k]`. A macro argument must not contain a comma outside parentheses.
 */
#ifndef FMU_GETSET_H
#define FMU_GETSET_H

#define FMU_CHECK_VR(limit)                                                                   \
    for (size_t k = 0; k < n; k++)                                                            \
        if (vr[k] >= (limit)) {                                                               \
            FMU_BAD_VR(s, vr[k]);                                                             \
            return fmi2Error;                                                                 \
        }

#define FMU_GETTER(name, type, limit, before, load)                                           \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, type v[]) {     \
        FMU_INSTANCE *s = (FMU_INSTANCE *)c;                                                  \
        FMU_CHECK_VR(limit)                                                                   \
        before;                                                                               \
        for (size_t k = 0; k < n; k++) {                                                      \
            load;                                                                             \
        }                                                                                     \
        return fmi2OK;                                                                        \
    }

#define FMU_SETTER(name, type, limit, store, after)                                           \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n,                 \
                    const type v[]) {                                                         \
        FMU_INSTANCE *s = (FMU_INSTANCE *)c;                                                  \
        FMU_CHECK_VR(limit)                                                                   \
        for (size_t k = 0; k < n; k++) {                                                      \
            store;                                                                            \
        }                                                                                     \
        after;                                                                                \
        return fmi2OK;                                                                        \
    }

#define FMU_NO_VALUES(name, type, what)                                                       \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t n, type v[]) {     \
        FMU_INSTANCE *s = (FMU_INSTANCE *)c;                                                  \
        (void)s; (void)vr; (void)v;                                                           \
        if (!n) return fmi2OK;                                                                \
        FMU_NONE(s, what);                                                                    \
        return fmi2Error;                                                                     \
    }

#endif
