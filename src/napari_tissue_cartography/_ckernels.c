/* The projection stage's hot loops, compiled ahead of time (at install) so that a projection
 * needs no JIT: UV rasterisation by bands of rows, btc's boundary band, and volume sampling by
 * rows. Plain C99 on raw pointers and sizes; the Python side (_clib.py, _kernels.py) checks
 * dtypes and contiguity, splits the work into bands and runs them on a thread pool through
 * ctypes (which releases the GIL). The arithmetic is that of the numpy references in
 * _kernels.py, in the same order, and is built with -ffp-contract=off: no fused multiply-add,
 * so a result does not depend on the CPU it was computed on.
 *
 * Arrays are C-contiguous: corner_uv (F, 3, 2) f64, corner_values (F, 3, K) f64, box (F, 4)
 * i64, out (K, H, W) f32 or f64, face_id (H, W) i32; volumes (Z, Y, X) of the dtype named by
 * a code (see VOL_TYPES), positions / normals (3, H, W) f32 or f64, sampled out (L, H, W)
 * f32 or f64.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>

#if defined(_WIN32)
#define NTC_API __declspec(dllexport)
#else
#define NTC_API __attribute__((visibility("default")))
#endif

#if defined(_MSC_VER)
#define NTC_INLINE static __forceinline
#define restrict __restrict
#else
#define NTC_INLINE static inline __attribute__((always_inline))
#endif

/* version of this ABI: _clib.py refuses a library built from another revision */
NTC_API int64_t ntc_abi_version(void) { return 2; }

/* floor/ceil results as indices; clamped far outside any grid first so that a huge (or NaN)
 * quotient never overflows the conversion */
NTC_INLINE int64_t to_index(double x)
{
    if (!(x > -4.0e18)) return (int64_t)-4e18;
    if (x > 4.0e18) return (int64_t)4e18;
    return (int64_t)x;
}

NTC_INLINE double min3(double a, double b, double c)
{
    double m = a < b ? a : b;
    return m < c ? m : c;
}

NTC_INLINE double max3(double a, double b, double c)
{
    double m = a > b ? a : b;
    return m > c ? m : c;
}

/* Pixel indices k with a*k + b in [lo, hi] (a may be negative), widened by margin, clipped. */
static void index_range(double lo, double hi, double a, double b, int64_t n, int64_t margin, int64_t *s,
                        int64_t *e)
{
    if (a == 0.0) {
        *s = 0;
        *e = (b >= lo - 1e-12 && b <= hi + 1e-12) ? n - 1 : -1;
        return;
    }
    double k0 = (lo - b) / a, k1 = (hi - b) / a;
    if (k0 > k1) {
        double t = k0;
        k0 = k1;
        k1 = t;
    }
    int64_t s_ = to_index(floor(k0)) - margin, e_ = to_index(ceil(k1)) + margin;
    *s = s_ > 0 ? s_ : 0;
    *e = e_ < n - 1 ? e_ : n - 1;
}

/* Barycentrics of (u, v) in triangle (u0, v0), (u1, v1), (u2, v2); inv_d = 1 / twice its area. */
NTC_INLINE void bary(double u, double v, double u0, double v0, double u1, double v1, double u2, double v2,
                     double inv_d, double *l0, double *l1, double *l2)
{
    double a = ((u - u0) * (v2 - v0) - (u2 - u0) * (v - v0)) * inv_d;
    double b = ((u1 - u0) * (v - v0) - (u - u0) * (v1 - v0)) * inv_d;
    *l0 = 1.0 - a - b;
    *l1 = a;
    *l2 = b;
}

/* Columns j in [*ja, *jb] where c + s*j >= -tol, widened by one for rounding; empty: ja > jb. */
NTC_INLINE void scan_range(double c, double s, double tol, int64_t *ja, int64_t *jb)
{
    double t = -tol - c;
    if (s > 0) {
        double lo = t / s;
        if (lo > (double)(*jb + 1)) {
            *ja = 1;
            *jb = 0;
            return;
        }
        int64_t k = to_index(floor(lo)) - 1;
        if (k > *ja) *ja = k;
    } else if (s < 0) {
        double hi = t / s;
        if (hi < (double)(*ja - 1)) {
            *ja = 1;
            *jb = 0;
            return;
        }
        int64_t k = to_index(ceil(hi)) + 1;
        if (k < *jb) *jb = k;
    } else if (c < -tol) {
        *ja = 1;
        *jb = 0;
    }
}

NTC_INLINE void put(void *out, int out_f32, int64_t k, double x)
{
    if (out_f32)
        ((float *)out)[k] = (float)x;
    else
        ((double *)out)[k] = x;
}

NTC_INLINE double get(const void *out, int out_f32, int64_t k)
{
    return out_f32 ? (double)((const float *)out)[k] : ((const double *)out)[k];
}

/* -- rasterisation ------------------------------------------------------------------------ */

/* row_band[i]: the band of row i (band b holds rows [b*h/n_bands, (b+1)*h/n_bands)). */
static void band_of_rows(int64_t h, int64_t n_bands, int64_t *row_band)
{
    for (int64_t b = 0; b < n_bands; b++)
        for (int64_t i = b * h / n_bands; i < (b + 1) * h / n_bands; i++) row_band[i] = b;
}

/* Pixel box (i0, i1, j0, j1) of each face (i1 < i0: not drawn) and, in count[band + 1], how
 * many faces reach into each band. count has n_bands + 1 zeroed entries; row_band (h) is
 * filled. */
NTC_API void ntc_raster_boxes(int64_t nf, const double *corner_uv, const uint8_t *face_ok, double au, double bu,
                              double av, double bv, int64_t h, int64_t w, int64_t n_bands, int64_t *box,
                              int64_t *count, int64_t *row_band)
{
    band_of_rows(h, n_bands, row_band);
    for (int64_t f = 0; f < nf; f++) {
        const double *c = corner_uv + 6 * f;
        double u0 = c[0], v0 = c[1], u1 = c[2], v1 = c[3], u2 = c[4], v2 = c[5];
        double d = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0);
        int64_t i0, i1, j0, j1;
        index_range(min3(v0, v1, v2), max3(v0, v1, v2), av, bv, h, 1, &i0, &i1);
        index_range(min3(u0, u1, u2), max3(u0, u1, u2), au, bu, w, 1, &j0, &j1);
        int64_t *bx = box + 4 * f;
        if (!face_ok[f] || d == 0.0 || i0 > i1 || j0 > j1) {
            bx[0] = 0;
            bx[1] = -1;
            bx[2] = 0;
            bx[3] = -1;
            continue;
        }
        bx[0] = i0;
        bx[1] = i1;
        bx[2] = j0;
        bx[3] = j1;
        for (int64_t b = row_band[i0]; b <= row_band[i1]; b++) count[b + 1]++;
    }
}

/* band_faces[fill[band]++] = f for every band each drawn face reaches, in face order. fill
 * starts at the cumulative counts (the first entry of each band); row_band from
 * ntc_raster_boxes. */
NTC_API void ntc_raster_fill(int64_t nf, const int64_t *box, const int64_t *row_band, int64_t *fill,
                             int64_t *band_faces)
{
    for (int64_t f = 0; f < nf; f++) {
        const int64_t *bx = box + 4 * f;
        if (bx[1] < bx[0]) continue;
        for (int64_t b = row_band[bx[0]]; b <= row_band[bx[1]]; b++) band_faces[fill[b]++] = f;
    }
}

/* Draw one band of rows: each covered pixel gets the barycentric mix of its face's corner
 * values, the lowest face index winning; components renorm_from..+2 rescaled to unit length
 * (-1: none); NaN and face_id -1 where nothing is drawn. Returns the band's count of pixels
 * strictly inside two triangles. */
NTC_INLINE int64_t raster_band(int64_t band, int64_t n_bands, const double *restrict corner_uv,
                               const double *restrict corner_values, int64_t k_dim, const int64_t *restrict box,
                               const int64_t *restrict band_start, const int64_t *restrict band_faces, double au,
                               double bu, double av, double bv, void *restrict out, const int out_f32,
                               int32_t *restrict face_id, int64_t h, int64_t w, int64_t renorm_from,
                               double inside_tol, double overlap_tol)
{
    const int64_t r0 = band * h / n_bands, r1 = (band + 1) * h / n_bands; /* r1 exclusive */
    const int64_t plane = h * w;
    /* NaN and -1 first, where nothing will be drawn: plain sequential stores, and the band
     * is then in cache for the drawing */
    for (int64_t p = r0 * w; p < r1 * w; p++) face_id[p] = -1;
    for (int64_t k = 0; k < k_dim; k++)
        for (int64_t p = r0 * w; p < r1 * w; p++) put(out, out_f32, k * plane + p, NAN);
    int64_t n_overlap = 0;
    for (int64_t q = band_start[band]; q < band_start[band + 1]; q++) {
        const int64_t f = band_faces[q];
        const int64_t *bx = box + 4 * f;
        const int64_t ia = bx[0] > r0 ? bx[0] : r0, ib = bx[1] < r1 - 1 ? bx[1] : r1 - 1;
        const double *c = corner_uv + 6 * f;
        const double u0 = c[0], v0 = c[1], u1 = c[2], v1 = c[3], u2 = c[4], v2 = c[5];
        const double inv_d = 1.0 / ((u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0));
        const double *cv = corner_values + 3 * k_dim * f;
        for (int64_t i = ia; i <= ib; i++) {
            const double v = av * (double)i + bv;
            /* scanline: the barycentrics are affine in j, l_k = c_k + s_k * j; keep the columns
             * where all three are >= -inside_tol (then test each pixel anyway) */
            double c0, c1, c2, e0, e1, e2;
            bary(bu, v, u0, v0, u1, v1, u2, v2, inv_d, &c0, &c1, &c2);
            bary(bu + au, v, u0, v0, u1, v1, u2, v2, inv_d, &e0, &e1, &e2);
            int64_t ja = bx[2], jb = bx[3];
            scan_range(c0, e0 - c0, inside_tol, &ja, &jb);
            if (ja <= jb) scan_range(c1, e1 - c1, inside_tol, &ja, &jb);
            if (ja <= jb) scan_range(c2, e2 - c2, inside_tol, &ja, &jb);
            for (int64_t j = ja; j <= jb; j++) {
                const double u = au * (double)j + bu;
                double l0, l1, l2;
                bary(u, v, u0, v0, u1, v1, u2, v2, inv_d, &l0, &l1, &l2);
                if (l0 < -inside_tol || l1 < -inside_tol || l2 < -inside_tol) continue;
                const int64_t p = i * w + j;
                const int32_t g = face_id[p];
                if (g >= 0) {
                    if (min3(l0, l1, l2) > overlap_tol) {
                        const double *gc = corner_uv + 6 * (int64_t)g;
                        const double gu0 = gc[0], gv0 = gc[1], gu1 = gc[2], gv1 = gc[3], gu2 = gc[4], gv2 = gc[5];
                        const double gd = (gu1 - gu0) * (gv2 - gv0) - (gu2 - gu0) * (gv1 - gv0);
                        double m0, m1, m2;
                        bary(u, v, gu0, gv0, gu1, gv1, gu2, gv2, 1.0 / gd, &m0, &m1, &m2);
                        if (min3(m0, m1, m2) > overlap_tol) n_overlap++;
                    }
                    continue;
                }
                face_id[p] = (int32_t)f;
                for (int64_t k = 0; k < k_dim; k++)
                    put(out, out_f32, k * plane + p, l0 * cv[k] + l1 * cv[k_dim + k] + l2 * cv[2 * k_dim + k]);
                if (renorm_from >= 0) {
                    const int64_t r = renorm_from * plane + p;
                    /* the stored (maybe float32) values, as the reference normalises them */
                    const double a = get(out, out_f32, r), b = get(out, out_f32, r + plane),
                                 cc = get(out, out_f32, r + 2 * plane);
                    const double nrm = sqrt(a * a + b * b + cc * cc);
                    if (nrm > 0) {
                        put(out, out_f32, r, a / nrm);
                        put(out, out_f32, r + plane, b / nrm);
                        put(out, out_f32, r + 2 * plane, cc / nrm);
                    }
                }
            }
        }
    }
    return n_overlap;
}

/* raster_band for float32 (out_f32) or float64 output, each compiled with its own stores */
NTC_API int64_t ntc_raster_band(int64_t band, int64_t n_bands, const double *corner_uv, const double *corner_values,
                                int64_t k_dim, const int64_t *box, const int64_t *band_start,
                                const int64_t *band_faces, double au, double bu, double av, double bv, void *out,
                                int out_f32, int32_t *face_id, int64_t h, int64_t w, int64_t renorm_from,
                                double inside_tol, double overlap_tol)
{
    if (out_f32)
        return raster_band(band, n_bands, corner_uv, corner_values, k_dim, box, band_start, band_faces, au, bu, av,
                           bv, out, 1, face_id, h, w, renorm_from, inside_tol, overlap_tol);
    return raster_band(band, n_bands, corner_uv, corner_values, k_dim, box, band_start, band_faces, au, bu, av, bv,
                       out, 0, face_id, h, w, renorm_from, inside_tol, overlap_tol);
}

/* btc's boundary band: uncovered pixels (face_id < 0) within sqrt(max_d2) UV of a boundary
 * edge take the value at the closest point of the closest edge. edge_uv (E, 2, 2) f64,
 * edge_values (E, 2, K) f64, best_d2 (H, W) f64 (+inf on entry). Returns the pixels filled. */
NTC_API int64_t ntc_boundary_band(int64_t ne, const double *edge_uv, const double *edge_values, int64_t k_dim,
                                  double au, double bu, double av, double bv, double max_d2, void *out,
                                  int out_f32, const int32_t *face_id, double *best_d2, int64_t h, int64_t w)
{
    const double r = sqrt(max_d2);
    const int64_t plane = h * w;
    int64_t n_band = 0;
    for (int64_t e = 0; e < ne; e++) {
        const double *c = edge_uv + 4 * e;
        const double ua = c[0], va = c[1], ub = c[2], vb = c[3];
        const double du = ub - ua, dv = vb - va;
        const double ll = du * du + dv * dv;
        const double *ev = edge_values + 2 * k_dim * e;
        int64_t i0, i1, j0, j1;
        index_range((ua < ub ? ua : ub) - r, (ua > ub ? ua : ub) + r, au, bu, w, 1, &j0, &j1);
        index_range((va < vb ? va : vb) - r, (va > vb ? va : vb) + r, av, bv, h, 1, &i0, &i1);
        for (int64_t i = i0; i <= i1; i++) {
            const double v = av * (double)i + bv;
            for (int64_t j = j0; j <= j1; j++) {
                const int64_t p = i * w + j;
                if (face_id[p] >= 0) continue;
                const double u = au * (double)j + bu;
                double t = 0.0;
                if (ll > 0) {
                    t = ((u - ua) * du + (v - va) * dv) / ll;
                    t = t > 0.0 ? t : 0.0;
                    t = t < 1.0 ? t : 1.0;
                }
                const double pu = ua + t * du - u, pv = va + t * dv - v;
                const double d2 = pu * pu + pv * pv;
                if (d2 <= max_d2 && d2 < best_d2[p]) {
                    if (best_d2[p] == INFINITY) n_band++;
                    best_d2[p] = d2;
                    for (int64_t k = 0; k < k_dim; k++)
                        put(out, out_f32, k * plane + p, (1.0 - t) * ev[k] + t * ev[k_dim + k]);
                }
            }
        }
    }
    return n_band;
}

/* -- volume sampling ---------------------------------------------------------------------- */

/* The volume dtypes, by the code _clib.py passes (numpy: uint8 uint16 float32 float64 int8
 * int16 int32 uint32 int64 uint64). */
#define VOL_TYPES(X)                                                                                    \
    X(0, uint8_t) X(1, uint16_t) X(2, float) X(3, double) X(4, int8_t) X(5, int16_t) X(6, int32_t)       \
    X(7, uint32_t) X(8, int64_t) X(9, uint64_t)

#define DEF_LOAD(code, T)                                                                               \
    NTC_INLINE double ld_##code(const void *p, int64_t k) { return (double)((const T *)p)[k]; }
VOL_TYPES(DEF_LOAD)

NTC_INLINE double ld_pos32(const void *p, int64_t k) { return (double)((const float *)p)[k]; }
NTC_INLINE double ld_pos64(const void *p, int64_t k) { return ((const double *)p)[k]; }

typedef double (*load_fn)(const void *, int64_t);

/* Lower index and weight along one axis; index -1 when outside [0, n-1] (also for NaN). */
NTC_INLINE int64_t axis_pos(double q, int64_t n, int order, double *f)
{
    *f = 0.0;
    if (!(q >= 0.0 && q <= (double)(n - 1))) return -1;
    if (order == 0) return (int64_t)floor(q + 0.5);
    int64_t i0 = (int64_t)floor(q);
    if (i0 >= n - 1) i0 = n >= 2 ? n - 2 : 0;
    *f = n == 1 ? 0.0 : q - (double)i0;
    return i0;
}

/* Rows i = row0, row0 + step, ... of the samples at (position + offset * unit normal) / spacing:
 * trilinear (order 1) or nearest (order 0), NaN outside [0, n-1] on any axis. The trilinear
 * fast path (order 1, every axis at least 2 long) multiplies by 1 / spacing and mixes as
 * a + f * (b - a); the general path divides by the spacing and mixes as (1 - f) a + f b. */
NTC_INLINE void sample_rows(int64_t row0, int64_t step, const void *vol, load_fn lv, int64_t nz, int64_t ny,
                            int64_t nx, const void *positions, const void *normals, load_fn lp, int64_t h,
                            int64_t w, const double *offsets, int64_t nl, const double *spacing, int order,
                            void *out, int out_f32)
{
    const int64_t plane = h * w, sy = nx, sz = ny * nx;
    const int fast = order == 1 && nz >= 2 && ny >= 2 && nx >= 2;
    const double isz = 1.0 / spacing[0], isy = 1.0 / spacing[1], isx = 1.0 / spacing[2];
    for (int64_t i = row0; i < h; i += step) {
        for (int64_t j = 0; j < w; j++) {
            const int64_t p = i * w + j;
            const double pz = lp(positions, p), py = lp(positions, p + plane), px = lp(positions, p + 2 * plane);
            if (fast && pz != pz) { /* outside the layout */
                for (int64_t li = 0; li < nl; li++) put(out, out_f32, li * plane + p, NAN);
                continue;
            }
            double a = lp(normals, p), b = lp(normals, p + plane), c = lp(normals, p + 2 * plane);
            const double nn = sqrt(a * a + b * b + c * c);
            if (nn > 0) {
                a /= nn;
                b /= nn;
                c /= nn;
            }
            for (int64_t li = 0; li < nl; li++) {
                const double o = offsets[li];
                const int64_t q = li * plane + p;
                if (fast) {
                    const double qz = (pz + o * a) * isz, qy = (py + o * b) * isy, qx = (px + o * c) * isx;
                    if (!(qz >= 0 && qz <= (double)(nz - 1) && qy >= 0 && qy <= (double)(ny - 1) && qx >= 0 &&
                          qx <= (double)(nx - 1))) {
                        put(out, out_f32, q, NAN);
                        continue;
                    }
                    int64_t iz = (int64_t)qz, iy = (int64_t)qy, ix = (int64_t)qx; /* floor for q >= 0 */
                    if (iz > nz - 2) iz = nz - 2; /* q = n-1 uses the last cell */
                    if (iy > ny - 2) iy = ny - 2;
                    if (ix > nx - 2) ix = nx - 2;
                    const double fz = qz - (double)iz, fy = qy - (double)iy, fx = qx - (double)ix;
                    const int64_t k = iz * sz + iy * sy + ix;
                    const double v000 = lv(vol, k), v010 = lv(vol, k + sy), v100 = lv(vol, k + sz),
                                 v110 = lv(vol, k + sz + sy);
                    const double c00 = v000 + fx * (lv(vol, k + 1) - v000);
                    const double c01 = v010 + fx * (lv(vol, k + sy + 1) - v010);
                    const double c10 = v100 + fx * (lv(vol, k + sz + 1) - v100);
                    const double c11 = v110 + fx * (lv(vol, k + sz + sy + 1) - v110);
                    const double c0 = c00 + fy * (c01 - c00), c1 = c10 + fy * (c11 - c10);
                    put(out, out_f32, q, c0 + fz * (c1 - c0));
                    continue;
                }
                double fz, fy, fx;
                const int64_t iz = axis_pos((pz + o * a) / spacing[0], nz, order, &fz);
                const int64_t iy = axis_pos((py + o * b) / spacing[1], ny, order, &fy);
                const int64_t ix = axis_pos((px + o * c) / spacing[2], nx, order, &fx);
                if (iz < 0 || iy < 0 || ix < 0) {
                    put(out, out_f32, q, NAN);
                    continue;
                }
                if (order == 0) {
                    put(out, out_f32, q, lv(vol, iz * sz + iy * sy + ix));
                    continue;
                }
                const int64_t jz = nz > 1 ? iz + 1 : iz, jy = ny > 1 ? iy + 1 : iy, jx = nx > 1 ? ix + 1 : ix;
                const double c00 = (1.0 - fx) * lv(vol, iz * sz + iy * sy + ix) + fx * lv(vol, iz * sz + iy * sy + jx);
                const double c01 = (1.0 - fx) * lv(vol, iz * sz + jy * sy + ix) + fx * lv(vol, iz * sz + jy * sy + jx);
                const double c10 = (1.0 - fx) * lv(vol, jz * sz + iy * sy + ix) + fx * lv(vol, jz * sz + iy * sy + jx);
                const double c11 = (1.0 - fx) * lv(vol, jz * sz + jy * sy + ix) + fx * lv(vol, jz * sz + jy * sy + jx);
                const double c0 = (1.0 - fy) * c00 + fy * c01, c1 = (1.0 - fy) * c10 + fy * c11;
                put(out, out_f32, q, (1.0 - fz) * c0 + fz * c1);
            }
        }
    }
}

/* Entry point of sample_rows for a volume dtype code and float32 (pos_f32) or float64
 * positions / normals; returns -1 for an unknown code. */
NTC_API int ntc_sample_rows(int64_t row0, int64_t step, const void *vol, int vol_code, int64_t nz, int64_t ny,
                            int64_t nx, const void *positions, const void *normals, int pos_f32, int64_t h,
                            int64_t w, const double *offsets, int64_t nl, const double *spacing, int order,
                            void *out, int out_f32)
{
#define CALL(code, LP, F32)                                                                              \
    sample_rows(row0, step, vol, ld_##code, nz, ny, nx, positions, normals, LP, h, w, offsets, nl, spacing,   \
                order, out, F32)
#define CASE(code, T)                                                                                    \
    case code:                                                                                           \
        if (pos_f32 && out_f32)                                                                          \
            CALL(code, ld_pos32, 1);                                                                     \
        else if (pos_f32)                                                                                \
            CALL(code, ld_pos32, 0);                                                                     \
        else if (out_f32)                                                                                \
            CALL(code, ld_pos64, 1);                                                                     \
        else                                                                                             \
            CALL(code, ld_pos64, 0);                                                                     \
        return 0;
    switch (vol_code) {
        VOL_TYPES(CASE)
    }
#undef CASE
#undef CALL
    return -1;
}

/* A valid extension module (the build makes one on every platform); _clib.py imports it to
 * find its path and then calls the functions above through ctypes. */
static struct PyModuleDef ckernels_module = {PyModuleDef_HEAD_INIT, "_ckernels",
                                             "Compiled projection kernels (called through ctypes).", -1, NULL};

PyMODINIT_FUNC PyInit__ckernels(void) { return PyModule_Create(&ckernels_module); }
