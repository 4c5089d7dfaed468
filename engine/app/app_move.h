/* app_move: the walker's body. A vertical cylinder (radius APP_RADIUS, eye
 * APP_EYE_HEIGHT above the feet) that slides along walls and furniture,
 * steps up and down by at most APP_STEP and follows the floor, all by ray
 * casts against the posed ray world (so a swinging door pushes too).
 * No SDL here: tests drive it directly.
 */
#ifndef MIRAGE_APP_MOVE_H
#define MIRAGE_APP_MOVE_H

#include <stdbool.h>

#include "ray.h"
#include "scn.h"

#define APP_RADIUS 0.25f      /* metres */
#define APP_EYE_HEIGHT 1.7f   /* metres above the feet */
#define APP_STEP 0.45f        /* highest step walked up without a jump */
#define APP_WALK_SPEED 1.6f   /* m/s */
#define APP_RUN_SPEED 4.0f    /* m/s, with Shift */

typedef struct app_player {
    float feet[3];
    float yaw_deg, pitch_deg; /* DESIGN §1 convention: yaw 0 looks along -z */
    float vy;                 /* vertical speed, m/s */
    bool grounded;
} app_player;

/* Places the player's eye at view->eye looking at view->at, then settles
 * the feet on the floor below (if any within reach). */
void app_player_spawn(app_player *p, const scn_view *view, const ray_world *w);
/* Moves by (forward, right) in [-1, 1] at walking or running speed for dt
 * seconds, with collision; gravity when nothing is underfoot. */
void app_player_move(app_player *p, const ray_world *w, float forward, float right, bool run, float dt);
/* Turns by mouse deltas (degrees); pitch is kept within +-89. */
void app_player_look(app_player *p, float dyaw_deg, float dpitch_deg);
void app_player_view(const app_player *p, float fov_deg, scn_view *out);

#endif
