/* test_motor.c - the step thread on an in-memory fake GPIO: exact step
 * counts and direction, the ENABLE interlock with the e-stop, stop and halt
 * requests, and position lookup by time. (Real libgpiod timing is in
 * tests/integration/itest_gpio.c.) */
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "firmware/gpio.h"
#include "firmware/motor.h"
#include "firmware/timeline.h"

#define FAKE_EDGES 4096

struct fake {
	struct gpio g;
	atomic_int level[PIN_COUNT];
	atomic_int rising_steps;
	atomic_int writes;
	atomic_llong step_ns[FAKE_EDGES];	/* times of the first rising edges */
};

static int64_t now_ns(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static int fake_set(struct gpio *g, enum pin_signal s, int v)
{
	struct fake *f = (struct fake *)g;

	atomic_fetch_add(&f->writes, 1);
	if (s == PIN_STEP && v && !atomic_load(&f->level[s])) {
		int n = atomic_fetch_add(&f->rising_steps, 1);

		if (n < FAKE_EDGES)
			atomic_store(&f->step_ns[n], now_ns());
	}
	atomic_store(&f->level[s], v);
	return 0;
}

static int fake_get(struct gpio *g, enum pin_signal s)
{
	return atomic_load(&((struct fake *)g)->level[s]);
}

static int fake_fd(struct gpio *g, enum pin_signal s)
{
	(void)g;
	(void)s;
	return -1;
}

static int fake_read(struct gpio *g, enum pin_signal s, struct gpio_event *ev)
{
	(void)g;
	(void)s;
	(void)ev;
	return -EAGAIN;
}

static void fake_close(struct gpio *g)
{
	(void)g;
}

static const struct gpio_ops fake_ops = { fake_set, fake_get, fake_fd, fake_read, fake_close };

static void fake_init(struct fake *f)
{
	memset(f, 0, sizeof(*f));
	f->g.ops = &fake_ops;
}

static int wait_done(struct motor *m, struct motor_result *r)
{
	struct pollfd p = { .fd = motor_done_fd(m), .events = POLLIN };

	if (poll(&p, 1, 20000) != 1)
		return -ETIMEDOUT;
	return motor_result(m, r);
}

static void test_exact_steps_both_directions(void **state)
{
	struct fake f;
	struct motor *m;
	struct motor_result r;
	struct timeline *tl = timeline_new(600);
	struct timeline_point a, b;

	(void)state;
	fake_init(&f);
	m = motor_new(&f.g, 0, NULL);
	assert_non_null(m);
	assert_int_equal(motor_enable(m, true), 0);
	assert_int_equal(atomic_load(&f.level[PIN_ENABLE]), 1);
	assert_int_equal(motor_move(m, 500, 5000, 50000, tl), 0);
	assert_int_equal(wait_done(m, &r), 0);
	assert_int_equal(r.end, MOTOR_END_COMPLETE);
	assert_int_equal(r.steps, 500);
	assert_int_equal(atomic_load(&f.rising_steps), 500);
	assert_int_equal(atomic_load(&f.level[PIN_DIR]), 0);
	assert_int_equal(atomic_load(&f.level[PIN_STEP]), 0);	/* pulse ended */
	assert_int_equal(motor_position(m), 500);
	assert_int_equal(timeline_count(tl), 502);
	timeline_get(tl, 0, &a);
	timeline_get(tl, 501, &b);
	assert_int_equal(a.step, 0);
	assert_int_equal(b.step, 500);
	assert_true(b.t_ns > a.t_ns);
	assert_int_equal(motor_move(m, -200, 5000, 50000, NULL), 0);
	assert_int_equal(wait_done(m, &r), 0);
	assert_int_equal(atomic_load(&f.level[PIN_DIR]), 1);
	assert_int_equal(motor_position(m), 300);
	printf("checked: +500 then -200 steps -> %d pulses, position %lld, DIR 1 for negative, "
	       "timeline %zu points from step 0 to 500 over %.1f ms\n",
	       atomic_load(&f.rising_steps), (long long)motor_position(m), timeline_count(tl),
	       (b.t_ns - a.t_ns) / 1e6);
	motor_free(m);
	assert_int_equal(atomic_load(&f.level[PIN_ENABLE]), 0);
	timeline_free(tl);
}

static void test_estop_interlock(void **state)
{
	struct fake f;
	struct motor *m;
	struct motor_result r;

	(void)state;
	fake_init(&f);
	m = motor_new(&f.g, 0, NULL);
	assert_non_null(m);
	assert_int_equal(motor_move(m, 10, 100, 100, NULL), -EPERM);	/* not enabled */
	assert_int_equal(motor_enable(m, true), 0);
	assert_int_equal(motor_move(m, 100000, 2000, 20000, NULL), 0);
	usleep(50000);
	motor_estop(m, true);
	assert_int_equal(atomic_load(&f.level[PIN_ENABLE]), 0);	/* at once */
	assert_int_equal(wait_done(m, &r), 0);
	assert_int_equal(r.end, MOTOR_END_HALTED);
	assert_true(r.steps > 0 && r.steps < 100000);
	assert_int_equal(motor_enable(m, true), -EPERM);
	assert_int_equal(atomic_load(&f.level[PIN_ENABLE]), 0);
	assert_int_equal(motor_move(m, 10, 100, 100, NULL), -EPERM);
	motor_estop(m, false);
	assert_int_equal(motor_enable(m, true), 0);
	assert_int_equal(atomic_load(&f.level[PIN_ENABLE]), 1);
	printf("checked: e-stop -> ENABLE 0 before the step thread saw it, move halted after "
	       "%lld steps, enable and moves refused until cleared\n", (long long)r.steps);
	motor_free(m);
}

static void test_stop_and_halt(void **state)
{
	struct fake f;
	struct motor *m;
	struct motor_result r;
	int64_t before;

	(void)state;
	fake_init(&f);
	m = motor_new(&f.g, 0, NULL);
	assert_non_null(m);
	motor_enable(m, true);
	/* 1000 steps/s^2: stopping from 500 steps/s takes 125 steps. */
	assert_int_equal(motor_move(m, 100000, 500, 1000, NULL), 0);
	usleep(800000);
	assert_int_equal(motor_move(m, 5, 100, 100, NULL), -EBUSY);
	before = motor_position(m);
	motor_stop(m);
	assert_int_equal(wait_done(m, &r), 0);
	assert_int_equal(r.end, MOTOR_END_STOPPED);
	/* 125 planned, plus steps issued while the request was on its way. */
	assert_true(motor_position(m) - before <= 130);
	assert_true(motor_position(m) - before >= 120);
	printf("checked: stop at step %lld -> decelerated over %lld more steps (125 planned "
	       "at 1000 steps/s^2, 120..130)\n", (long long)before, (long long)(motor_position(m) - before));
	{
		/* The deceleration's timing, from kinematics rather than from
		 * firmware/profile.c: stopping at 1000 steps/s^2 to stand still on
		 * the last step, the last j steps take sqrt(2 j / a) s. Checked
		 * over the last 1, 5, 25 and 100 steps within 5 % + 2 ms (two
		 * edge times each: robust to scheduling jitter). A deceleration at
		 * another rate, or none, is off by far more. */
		int n = atomic_load(&f.rising_steps);
		static const int span[] = { 1, 5, 25, 100 };

		assert_true(n > 100 && n <= FAKE_EDGES);
		for (size_t i = 0; i < sizeof(span) / sizeof(span[0]); i++) {
			double got = (atomic_load(&f.step_ns[n - 1]) -
				      atomic_load(&f.step_ns[n - 1 - span[i]])) / 1e9;
			double want = sqrt(2.0 * span[i] / 1000.0);
			printf("checked: the last %d steps of the stop took %.1f ms (kinematics %.1f ms "
			       "+- 5 %% + 2 ms)\n", span[i], got * 1e3, want * 1e3);
			assert_true(fabs(got - want) <= 0.05 * want + 0.002);
		}
	}
	assert_int_equal(motor_move(m, 100000, 500, 1000, NULL), 0);
	usleep(300000);
	motor_halt(m);
	before = motor_position(m);
	assert_int_equal(wait_done(m, &r), 0);
	assert_int_equal(r.end, MOTOR_END_HALTED);
	assert_true(motor_position(m) - before <= 1);
	printf("checked: halt -> at most 1 more step (%lld)\n",
	       (long long)(motor_position(m) - before));
	motor_free(m);
}

static void test_position_at_time(void **state)
{
	struct fake f;
	struct motor *m;
	struct motor_result r;
	int64_t t10, t11;

	(void)state;
	fake_init(&f);
	m = motor_new(&f.g, 0, NULL);
	assert_non_null(m);
	motor_enable(m, true);
	assert_int_equal(motor_move(m, 40, 200, 2000, NULL), 0);
	assert_int_equal(wait_done(m, &r), 0);
	t10 = atomic_load(&f.step_ns[9]);	/* 10th rising edge */
	t11 = atomic_load(&f.step_ns[10]);
	assert_int_equal(motor_position_at(m, t10), 10);
	assert_int_equal(motor_position_at(m, (t10 + t11) / 2), 10);
	assert_int_equal(motor_position_at(m, t11), 11);
	assert_int_equal(motor_position_at(m, now_ns()), 40);
	assert_int_equal(motor_position_at(m, 0), 0);	/* before the kept steps */
	printf("checked: position at the 10th edge = 10, between = 10, at the 11th = 11, "
	       "now = 40, long ago = 0\n");
	motor_free(m);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_exact_steps_both_directions),
		cmocka_unit_test(test_estop_interlock),
		cmocka_unit_test(test_stop_and_halt),
		cmocka_unit_test(test_position_at_time),
	};
	return cmocka_run_group_tests_name("motor", tests, NULL, NULL);
}
