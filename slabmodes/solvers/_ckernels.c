/* Compiled kernels for real symmetric banded matrices: Sturm counts, inverse iteration, windows.
 *
 * Loaded through ctypes by _native.py; built once, when the package is installed (setup.py: an
 * optional setuptools extension in the package folder; without a C compiler the sector engine
 * solves each sector by LAPACK instead).  Never compiled at run time.
 *
 * Why these kernels and not LAPACK's dsbevx: a window of m eigenvalues of a banded matrix of order n
 * costs LAPACK a band reduction of about 6 n^2 kd flops whatever m is; a Sturm count (unpivoted
 * LDL^T of A - sigma I) costs n kd^2 flops, and a safeguarded Rayleigh-quotient iteration converges
 * in 2-4 factorizations per isolated eigenvalue, so a window costs about 10 m n kd^2 flops and
 * returns the vectors with it.  For the slabs' sectors (kd = 5 or 11, windows of a few to a few
 * dozen modes) that is several times less work than the reduction, and O(n) per mode at any
 * thickness.
 *
 * The factorization is unpivoted (Sylvester's law needs a congruence, and the count is then exact
 * whenever no pivot is tiny); its element growth is returned and watched (the callers take the
 * count from block cyclic reduction with eigen-decomposed pivots when it exceeds 1e6, and the
 * window kernels fail above 1e8), and every pair is accepted only on its true residual
 * ||A x - lambda x||.  A matrix on which any of this fails makes the kernel report FAILED, and the
 * caller falls back to LAPACK: nothing is returned uncertified.
 *
 * Storage: LAPACK's lower band ``ab[d * n + j] = A[j + d, j]`` (d = 0 .. kd), row-major (kd+1, n)
 * as numpy holds it; eigenvector blocks V, HV are row-major (n, ldv).
 * Flags: -O3 -ffp-contract=off -fno-fast-math (no FMA contraction: the same results on every CPU
 * that has IEEE doubles, whatever its vector units).
 */
#ifdef SLABMODES_EXTENSION
/* Built as a setuptools extension (setup.py): an importable, empty module, so that tools walking the
 * package can import it; the kernels themselves are called through ctypes. */
#include <Python.h>
static struct PyModuleDef sm_module = {PyModuleDef_HEAD_INIT, "_ckernels",
                                       "Banded kernels of the sector engine (called through ctypes).", -1, NULL};
PyMODINIT_FUNC PyInit__ckernels(void) { return PyModule_Create(&sm_module); }
#endif
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define OK 0
#define FAILED 1
#define RQI_LOOSE 1e-8

static inline int64_t imin(int64_t a, int64_t b) { return a < b ? a : b; }

/* The bodies are inlined with kd a compile-time constant where it is one of the slabs' sector widths
 * (kd = 5: three components per layer; kd = 11: six), so the short inner loops unroll; the results
 * are the same operations in the same order. */
#define SM_INLINE static inline __attribute__((always_inline))

SM_INLINE int64_t ldl_body(const double *ab, int64_t n, int64_t kd, double sigma, double *work,
                           double *smallest_out, double *growth_out)
{
    int64_t neg = 0, b = (kd + 1) / 2;
    double smallest = INFINITY, growth = 0.0;
    memcpy(work, ab, sizeof(double) * (size_t)((kd + 1) * n));
    for (int64_t j = 0; j < n; j++) work[j] -= sigma;
    for (int64_t j = 0; j < n; j++) {
        double dj = work[j];
        if (dj < 0.0) neg++;
        double a = fabs(dj);
        if (a < smallest) smallest = a;
        if (dj == 0.0) { dj = 1e-300; work[j] = dj; }
        int64_t m = imin(kd - j % b, n - 1 - j);
        for (int64_t i = 1; i <= m; i++) {
            double li = work[i * n + j] / dj;
            if (fabs(li) > growth) growth = fabs(li);
            for (int64_t p = i; p <= m; p++)
                work[(p - i) * n + j + i] -= work[p * n + j] * li;
            work[i * n + j] = li;
        }
    }
    *smallest_out = smallest;
    *growth_out = growth;
    return neg;
}

int64_t sm_ldl(const double *ab, int64_t n, int64_t kd, double sigma, double *work,
               double *smallest_out, double *growth_out)
{
    if (kd == 5) return ldl_body(ab, n, 5, sigma, work, smallest_out, growth_out);
    if (kd == 11) return ldl_body(ab, n, 11, sigma, work, smallest_out, growth_out);
    return ldl_body(ab, n, kd, sigma, work, smallest_out, growth_out);
}

SM_INLINE void ldl_solve_body(const double *work, int64_t n, int64_t kd, double *x)
{
    int64_t b = (kd + 1) / 2;
    for (int64_t j = 0; j < n; j++) {
        int64_t m = imin(kd - j % b, n - 1 - j);
        double xj = x[j];
        for (int64_t i = 1; i <= m; i++) x[j + i] -= work[i * n + j] * xj;
    }
    for (int64_t j = 0; j < n; j++) x[j] /= work[j];
    for (int64_t j = n - 1; j >= 0; j--) {
        int64_t m = imin(kd - j % b, n - 1 - j);
        double s = x[j];
        for (int64_t i = 1; i <= m; i++) s -= work[i * n + j] * x[j + i];
        x[j] = s;
    }
}

void sm_ldl_solve(const double *work, int64_t n, int64_t kd, double *x)
{
    if (kd == 5) ldl_solve_body(work, n, 5, x);
    else if (kd == 11) ldl_solve_body(work, n, 11, x);
    else ldl_solve_body(work, n, kd, x);
}

SM_INLINE void matvec_body(const double *ab, int64_t n, int64_t kd, const double *x, double *y)
{
    for (int64_t j = 0; j < n; j++) y[j] = ab[j] * x[j];
    for (int64_t d = 1; d <= kd; d++) {
        /* two loops a diagonal (each vectorises; every y[i] gets its two terms in the same order as one
         * interleaved loop: the one from below, j = i - d, before the one from above, j = i) */
        const double *row = ab + d * n;
        for (int64_t j = 0; j < n - d; j++) y[j + d] += row[j] * x[j];
        for (int64_t j = 0; j < n - d; j++) y[j] += row[j] * x[j + d];
    }
}

void sm_matvec(const double *ab, int64_t n, int64_t kd, const double *x, double *y)
{
    if (kd == 5) matvec_body(ab, n, 5, x, y);
    else if (kd == 11) matvec_body(ab, n, 11, x, y);
    else matvec_body(ab, n, kd, x, y);
}

static double normalize(double *x, int64_t n)
{
    double s = 0.0;
    for (int64_t i = 0; i < n; i++) s += x[i] * x[i];
    s = sqrt(s);
    for (int64_t i = 0; i < n; i++) x[i] /= s;
    return s;
}

/* Modified Gram-Schmidt of x against columns first..last-1 of V (twice). */
static void orthogonalize(double *x, const double *V, int64_t ldv, int64_t n, int64_t first, int64_t last)
{
    for (int r = 0; r < 2; r++)
        for (int64_t c = first; c < last; c++) {
            double s = 0.0;
            for (int64_t i = 0; i < n; i++) s += V[i * ldv + c] * x[i];
            for (int64_t i = 0; i < n; i++) x[i] -= s * V[i * ldv + c];
        }
}

static double residual(const double *ab, int64_t n, int64_t kd, const double *x, double lam, double *y)
{
    sm_matvec(ab, n, kd, x, y);
    double r = 0.0;
    for (int64_t i = 0; i < n; i++) { double t = y[i] - lam * x[i]; r += t * t; }
    return sqrt(r);
}

/* The LCG of _kernels.py: int64 arithmetic that wraps, masked to 63 bits. */
static void random_start(double *x, int64_t n, int64_t *state)
{
    uint64_t s = (uint64_t)*state;
    for (int64_t i = 0; i < n; i++) {
        s = (s * 6364136223846793005ULL + 1442695040888963407ULL) & 0x7FFFFFFFFFFFFFFFULL;
        x[i] = (double)(s >> 11) / 4503599627370496.0 - 1.0;
    }
    *state = (int64_t)s;
}

int64_t sm_vectors_for(const double *ab, int64_t n, int64_t kd, const double *lam, int64_t m,
                       double cluster_gap, double norm, double rtol, int64_t seed,
                       double *V, double *HV, int64_t ldv, double *res, double *work, int64_t *calls)
{
    int64_t state = seed, first = 0;
    double smallest, growth;
    double *x = malloc(sizeof(double) * (size_t)n), *y = malloc(sizeof(double) * (size_t)n);
    int64_t status = OK;
    if (!x || !y) { status = FAILED; goto done; }
    for (int64_t c = 0; c < m; c++) {
        if (c > 0 && lam[c] - lam[c - 1] > cluster_gap) first = c;
        double sigma = lam[c] + (double)(c - first) * 1e-15 * norm;
        calls[2]++;
        sm_ldl(ab, n, kd, sigma, work, &smallest, &growth);
        if (growth > 1e8) { status = FAILED; goto done; }
        random_start(x, n, &state);
        orthogonalize(x, V, ldv, n, first, c);
        normalize(x, n);
        int ok = 0;
        double r = 0.0;
        for (int it = 0; it < 6; it++) {
            sm_ldl_solve(work, n, kd, x);
            orthogonalize(x, V, ldv, n, first, c);
            double s = normalize(x, n);
            if (!isfinite(s)) { status = FAILED; goto done; }
            r = residual(ab, n, kd, x, lam[c], y);
            if (r <= rtol * norm && it >= 1) { ok = 1; break; }
        }
        if (!ok) { status = FAILED; goto done; }
        for (int64_t i = 0; i < n; i++) { V[i * ldv + c] = x[i]; HV[i * ldv + c] = y[i]; }
        res[c] = r;
    }
done:
    free(x);
    free(y);
    return status;
}

static double rayleigh(const double *ab, int64_t n, int64_t kd, const double *x, double *y, double *r_out)
{
    sm_matvec(ab, n, kd, x, y);
    double rho = 0.0, r = 0.0;
    for (int64_t i = 0; i < n; i++) rho += x[i] * y[i];
    for (int64_t i = 0; i < n; i++) { double t = y[i] - rho * x[i]; r += t * t; }
    *r_out = sqrt(r);
    return rho;
}

/* One eigenpair in (a, b] holding exactly one eigenvalue (na below a): safeguarded RQI. */
static int64_t rqi(const double *ab, int64_t n, int64_t kd, double a, double b, int64_t na, double norm,
                   double rtol, int64_t seed, double *x, double *y, double *work, int64_t max_steps,
                   int64_t *calls, double *rho_out, double *r_out)
{
    int64_t state = seed;
    random_start(x, n, &state);
    normalize(x, n);
    double sigma = 0.5 * (a + b), lo = a, hi = b, rho = sigma, r = INFINITY, smallest, growth;
    for (int64_t step = 0; step < max_steps; step++) {
        calls[1]++;
        int64_t neg = sm_ldl(ab, n, kd, sigma, work, &smallest, &growth);
        if (growth > 1e8) { sigma = lo + 0.37 * (hi - lo); continue; }
        sm_ldl_solve(work, n, kd, x);
        double s = normalize(x, n);
        if (step == 0) {  /* a second solve on the first factorization: the random start's other components
                             fall by the ratio once more for a solve's cost, not a factorization's */
            sm_ldl_solve(work, n, kd, x);
            s = normalize(x, n);
        }
        if (!isfinite(s)) { *rho_out = rho; *r_out = r; return FAILED; }
        rho = rayleigh(ab, n, kd, x, y, &r);
        if (r <= RQI_LOOSE * norm && lo < rho && rho <= hi) {
            sm_ldl_solve(work, n, kd, x);
            normalize(x, n);
            rho = rayleigh(ab, n, kd, x, y, &r);
            if (r <= rtol * norm && lo < rho && rho <= hi) { *rho_out = rho; *r_out = r; return OK; }
            sigma = (lo < rho && rho < hi) ? rho : 0.5 * (lo + hi);
            continue;
        }
        if (neg > na) hi = hi < sigma ? hi : sigma;
        else lo = lo > sigma ? lo : sigma;
        sigma = (lo < rho && rho < hi) ? rho : 0.5 * (lo + hi);
    }
    *rho_out = rho;
    *r_out = r;
    return FAILED;
}

int64_t sm_window_pairs(const double *ab, int64_t n, int64_t kd, double lo, double hi, int64_t c_lo, int64_t c_hi,
                        double norm, double rtol, double cluster_rtol, int64_t seed, int64_t max_modes,
                        double *lam_out, double *V, double *HV, int64_t ldv, double *res, double *work,
                        int64_t *calls, int64_t *found_out)
{
    int64_t m = c_hi - c_lo, found = 0, status = OK, top = 1, cap = 4 * m + 8;
    *found_out = 0;
    if (m > max_modes) return FAILED;
    double *sa = malloc(sizeof(double) * (size_t)cap), *sb = malloc(sizeof(double) * (size_t)cap);
    int64_t *ca = malloc(sizeof(int64_t) * (size_t)cap), *cb = malloc(sizeof(int64_t) * (size_t)cap);
    double *x = malloc(sizeof(double) * (size_t)n), *y = malloc(sizeof(double) * (size_t)n);
    double *Vk = NULL, *HVk = NULL, *rk = NULL, *lamk = NULL;
    double smallest, growth;
    if (!sa || !sb || !ca || !cb || !x || !y) { status = FAILED; goto done; }
    sa[0] = lo; sb[0] = hi; ca[0] = c_lo; cb[0] = c_hi;
    while (top > 0) {
        top--;
        double a = sa[top], b = sb[top];
        int64_t na = ca[top], nb = cb[top], k = nb - na;
        if (k == 0) continue;
        if (k == 1) {
            double rho, r;
            if (rqi(ab, n, kd, a, b, na, norm, rtol, seed + 7919 * found, x, y, work, 60, calls, &rho, &r) != OK) {
                status = FAILED; goto done;
            }
            lam_out[found] = rho;
            res[found] = r;
            for (int64_t i = 0; i < n; i++) { V[i * ldv + found] = x[i]; HV[i * ldv + found] = y[i]; }
            found++;
            continue;
        }
        if (b - a <= cluster_rtol * norm) {
            double mid = 0.5 * (a + b);
            lamk = malloc(sizeof(double) * (size_t)k);
            Vk = calloc((size_t)(n * k), sizeof(double));
            HVk = malloc(sizeof(double) * (size_t)(n * k));
            rk = malloc(sizeof(double) * (size_t)k);
            if (!lamk || !Vk || !HVk || !rk) { status = FAILED; goto done; }
            for (int64_t c = 0; c < k; c++) lamk[c] = mid;
            if (sm_vectors_for(ab, n, kd, lamk, k, 2.0 * (b - a) + 1e-300, norm, 1e3 * rtol, seed + found,
                               Vk, HVk, k, rk, work, calls) != OK) { status = FAILED; goto done; }
            for (int64_t c = 0; c < k; c++) {
                lam_out[found] = mid;
                res[found] = rk[c];
                for (int64_t i = 0; i < n; i++) {
                    V[i * ldv + found] = Vk[i * k + c];
                    HV[i * ldv + found] = HVk[i * k + c];
                }
                found++;
            }
            free(lamk); free(Vk); free(HVk); free(rk);
            lamk = Vk = HVk = rk = NULL;
            continue;
        }
        double mid = 0.5 * (a + b);
        calls[0]++;
        int64_t nm = sm_ldl(ab, n, kd, mid, work, &smallest, &growth);
        if (growth > 1e8 || nm < na || nm > nb) {
            mid = a + 0.61803 * (b - a);
            nm = sm_ldl(ab, n, kd, mid, work, &smallest, &growth);
            if (growth > 1e8 || nm < na || nm > nb) { status = FAILED; goto done; }
        }
        if (top + 2 > cap) { status = FAILED; goto done; }
        sa[top] = mid; sb[top] = b; ca[top] = nm; cb[top] = nb; top++;
        sa[top] = a; sb[top] = mid; ca[top] = na; cb[top] = nm; top++;
    }
done:
    *found_out = found;
    free(sa); free(sb); free(ca); free(cb); free(x); free(y);
    free(lamk); free(Vk); free(HVk); free(rk);
    return status;
}

/* ---- A PCSHELL apply for SLEPc's shift-and-invert (the slepc backend's sector route): y = (A - sigma I)^-1 x
 * by the LDL^T above at the ST's current shift, refactored only when that shift changes.  It has no numba
 * twin: without the C build the route applies the same kernels from Python (PCPYTHON).  PETSc and SLEPc are
 * not needed to build this file: their functions come in as pointers (sm_shell_t), PCShellGetContext once
 * per process (sm_shell_set_get_context). */
typedef int (*sm_fn_get_context)(void *pc, void *ctx);
typedef int (*sm_fn_get_shift)(void *st, double *shift);
typedef int (*sm_fn_array_read)(void *vec, const double **a);
typedef int (*sm_fn_array)(void *vec, double **a);

/* One sector's factorization, shared by every PC applying it (their STs move the shift in turn). */
typedef struct {
    const double *ab;
    double *work;
    int64_t n, kd;
    double sigma;
    int64_t factored, bad, factorizations, applies;
} sm_factor_t;

/* The context of one PC: its ST (for the shift), the shared factorization, PETSc's vector accessors. */
typedef struct {
    sm_factor_t *f;
    void *st;
    sm_fn_get_shift get_shift;
    sm_fn_array_read get_read, restore_read;
    sm_fn_array get, restore;
} sm_shell_t;

static sm_fn_get_context sm_pc_get_context = NULL;

void sm_shell_set_get_context(void *fn) { sm_pc_get_context = (sm_fn_get_context)fn; }

int sm_shell_apply(void *pc, void *x, void *y)
{
    sm_shell_t *c = NULL;
    if (!sm_pc_get_context) return 1;
    int ierr = sm_pc_get_context(pc, (void *)&c);
    if (ierr) return ierr;
    if (!c || !c->f) return 1;
    sm_factor_t *f = c->f;
    double sigma;
    if ((ierr = c->get_shift(c->st, &sigma))) return ierr;
    if (!f->factored || sigma != f->sigma) {
        double smallest, growth;
        sm_ldl(f->ab, f->n, f->kd, sigma, f->work, &smallest, &growth);
        f->sigma = sigma;
        f->factored = 1;
        f->factorizations++;
        if (!(growth <= 1e8 && smallest > 0.0)) f->bad = 1;
    }
    const double *xa;
    double *ya;
    if ((ierr = c->get_read(x, &xa))) return ierr;
    if ((ierr = c->get(y, &ya))) { c->restore_read(x, &xa); return ierr; }
    memcpy(ya, xa, sizeof(double) * (size_t)f->n);
    sm_ldl_solve(f->work, f->n, f->kd, ya);
    f->applies++;
    if ((ierr = c->restore(y, &ya))) { c->restore_read(x, &xa); return ierr; }
    return c->restore_read(x, &xa);
}
