/* The raster against closed-form pixels (tests/analytic.h, the same scenes
 * and expectations as the tracer's in test_trace.c): lit glass at about 60
 * degrees, a mirror seen in a mirror, a mirror seen through glass, a
 * Blinn-Phong highlight. Virtual objects from a one-thread system the frame
 * waits for (as `mirage render` does), the default lattice; every value read
 * before its rounding to 8 bits (rdr_offscreen_float).
 *
 * Tolerances: half an 8-bit level (2e-3) in what the PNG would encode. The
 * frame is accumulated in an R16G16B16A16_SFLOAT target, so each blend of a
 * portal's layers rounds the linear sum to 11 significant bits (a linear
 * 0.27 is kept within 1.2e-4, 2.5e-4 encoded, per rounding): the measured
 * errors below are those roundings. Each test also checks that the change a
 * wrong model would make is several times the tolerance. */
#include "analytic.h"
#include "gpu_util.h"
#include "vob.h"

typedef struct an_gpu {
    gpu_ctx c;
    vob_system *vs;
} an_gpu;

static void an_gpu_begin(an_gpu *g, const an_scene *a)
{
    gpu_ctx_begin(&g->c, a->s, AN_W, AN_H, 1);
    char err[256];
    T_ASSERT_EQ(vob_system_create(a->s, &(vob_system_desc){ .threads = 1 }, &g->vs, err, sizeof err), CORE_OK);
    rdr_world_set_vobj(g->c.world,
                       &(rdr_vobj_desc){ .system = g->vs, .sync = true, .tolerance = VOB_DEFAULT_TOLERANCE });
}

static void an_gpu_end(an_gpu *g)
{
    gpu_ctx_end(&g->c);
    vob_system_destroy(g->vs);
}

/* One frame, before rounding (encoded), with its stats; dumped as `name`. */
static float *an_raster(an_gpu *g, const an_scene *a, bool lit, int depth, rdr_stats *st, const char *name)
{
    rdr_settings set = { .method = RDR_METHOD_VOBJ, .shading = lit ? RDR_SHADING_LIT : RDR_SHADING_UNLIT,
                         .depth = depth };
    img i = gpu_ctx_render(&g->c, &a->view, set, st);
    img_dump(&i, name);
    img_free(&i);
    float *rgb = core_malloc((size_t)AN_W * AN_H * 3 * sizeof(float));
    rdr_offscreen_float(g->c.off, lit, rgb);
    return rgb;
}

T_TEST(lit_glass_at_sixty_degrees_is_schlick_f_of_the_reflection_plus_the_rest_tf_times_the_refraction)
{
    an_scene a = an_glass_scene();
    an_gpu g;
    an_gpu_begin(&g, &a);
    rdr_stats st;
    float *lit = an_raster(&g, &a, true, 1, &st, "analytic_glass_lit");
    T_ASSERT_EQ(st.vobj_layers, 2); // reflection and refraction
    T_ASSERT(st.portal_pixels_glass > 20000);
    float *unlit = an_raster(&g, &a, false, 1, NULL, "analytic_glass_unlit");
    float *cut = an_raster(&g, &a, true, 0, NULL, "analytic_glass_depth0");
    an_glass_report r = an_measure_glass(&a, lit, unlit, cut);
    an_glass_print("raster", &r);
    T_ASSERT(r.judged > 20000);
    // Measured 9.6e-4 lit (two layers, two roundings), 8.8e-5 unlit, 0 at
    // depth 0; water's index (F0 0.020 for 0.040) would move every judged
    // pixel by 0.018 at least, F R + Tf T (no 1 - F) by 0.012, (1 - F) Tf T
    // alone by 0.066.
    T_ASSERT(r.closest_wrong > 0.01 && r.closest_missing > 0.01 && r.closest_no_one_minus_f > 0.01);
    T_ASSERT_LE(r.worst_lit, 2e-3);
    T_ASSERT_LE(r.worst_unlit, 2e-3);
    T_ASSERT_LE(r.worst_cut, 0); // the depth limit at the pane: black
    core_free(lit);
    core_free(unlit);
    core_free(cut);
    an_gpu_end(&g);
    scn_destroy(a.s);
    gpu_assert_no_validation_messages();
}

T_TEST(a_mirror_seen_in_a_mirror_shows_the_target_where_the_double_reflection_puts_it)
{
    an_scene a = an_chain_scene();
    an_gpu g;
    an_gpu_begin(&g, &a);
    for (int depth = 1; depth <= 2; depth++) {
        rdr_stats st;
        char name[64];
        snprintf(name, sizeof name, "analytic_chain_depth%d", depth);
        float *rgb = an_raster(&g, &a, false, depth, &st, name);
        T_ASSERT_EQ(st.depth_reached, (uint32_t)depth);
        an_chain_report r = an_measure_chain(&a, rgb, depth);
        an_chain_print("raster", depth, &r);
        T_ASSERT(r.judged > 5000);
        // Measured 9.5e-5 at depth 1, 5.9e-4 at depth 2 (unlit, linear); the
        // smallest own share, (1 - KsA) KdA = 0.01 in red, is five times the
        // tolerance.
        T_ASSERT_LE(r.worst, 2e-3);
        if (depth == 1) {
            T_ASSERT_EQ(r.measured, 0); // B at the depth limit shows its own share only
        } else {
            T_ASSERT(r.expected > 100);
            // The same 191 pixels as the test's own double reflection
            // (measured: none differs), their centroid within a tenth of a
            // pixel of the target's centre mirrored in B then A (0.05 px).
            T_ASSERT_EQ(r.differ, 0);
            T_ASSERT_NEAR(r.cx, r.px, 0.1);
            T_ASSERT_NEAR(r.cy, r.py, 0.1);
        }
        core_free(rgb);
    }
    an_gpu_end(&g);
    scn_destroy(a.s);
    gpu_assert_no_validation_messages();
}

T_TEST(a_mirror_seen_through_glass_shows_tf_times_its_blend_unlit)
{
    an_scene a = an_mirror_glass_scene();
    an_gpu g;
    an_gpu_begin(&g, &a);
    for (int depth = 1; depth <= 2; depth++) {
        char name[64];
        snprintf(name, sizeof name, "analytic_mirror_glass_depth%d", depth);
        float *rgb = an_raster(&g, &a, false, depth, NULL, name);
        an_mg_report r = an_measure_mirror_glass(&a, rgb, depth);
        printf("# raster, mirror behind glass depth %d: %d pixels, worst |image - expected| %.2e\n", depth, r.judged,
               r.worst);
        T_ASSERT(r.judged > 5000);
        // Measured 6.5e-5 at depth 1, 6.3e-4 at depth 2 (unlit, linear); the
        // mirror's own share Tf (1 - Ks) Kd is 0.009 in blue, at least.
        T_ASSERT(r.least_own > 4e-3);
        T_ASSERT_LE(r.worst, 2e-3);
        core_free(rgb);
    }
    an_gpu_end(&g);
    scn_destroy(a.s);
    gpu_assert_no_validation_messages();
}

T_TEST(a_blinn_phong_highlight_peaks_where_the_half_vector_is_the_normal)
{
    an_scene a = an_highlight_scene();
    an_gpu g;
    an_gpu_begin(&g, &a);
    float *rgb = an_raster(&g, &a, true, 1, NULL, "analytic_highlight");
    an_hl_report r = an_measure_highlight(&a, rgb);
    an_highlight_print("raster", &r);
    // The brightest pixel is the test's own formula's, and holds the H = N
    // point (0.41 and 0.36 px from its centre).
    T_ASSERT_EQ(r.bx, r.ex);
    T_ASSERT_EQ(r.by, r.ey);
    T_ASSERT_EQ(r.bx, (int)floor(r.hx));
    T_ASSERT_EQ(r.by, (int)floor(r.hy));
    // Measured 3.3e-4 over the floor; N.L at the peak is 0.74, so a highlight
    // scaled by it, or normalised by (Ns + 8) / 8 pi, is off by a tenth or more.
    T_ASSERT_LE(r.worst, 2e-3);
    core_free(rgb);
    an_gpu_end(&g);
    scn_destroy(a.s);
    gpu_assert_no_validation_messages();
}

int main(int argc, char **argv) { return gpu_finish(t_main(argc, argv)); }
