/* itest_gpio.c - the real libgpiod wrapper (gpio_gpiod.c), the step thread
 * (motor.c) and the e-stop thread (estop.c) against an emulated gpiochip:
 * logical levels with active-low, input edges, exact step counts with the
 * step timeline, and the e-stop disabling the driver from its edge. */
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "board/emu/emu_devices.h"
#include "firmware/gpio.h"
#include "firmware/motor.h"
#include "firmware/pinmap.h"
#include "firmware/station_priv.h"
#include "firmware/timeline.h"

#define WATCH_EDGES 1024

struct watch {
	pthread_mutex_t lock;
	int steps;		/* rising edges on STEP */
	int64_t step_ns[WATCH_EDGES];	/* when the chip saw them (first ones) */
	int64_t enable_off_ns;	/* when ENABLE went inactive (physical 1) */
	int enable_phys;
};

static struct emu_bed *bed;
static struct emu_gpio *chip;
static struct watch w = { .lock = PTHREAD_MUTEX_INITIALIZER };
static struct pinmap pm;

static void on_change(void *ctx, unsigned line, int value, int64_t ts_ns)
{
	(void)ctx;
	pthread_mutex_lock(&w.lock);
	if (line == 0 && value == 1) {
		if (w.steps < WATCH_EDGES)
			w.step_ns[w.steps] = ts_ns;
		w.steps++;
	}
	if (line == 2) {
		if (value == 1 && w.enable_phys == 0)
			w.enable_off_ns = ts_ns;
		w.enable_phys = value;
	}
	pthread_mutex_unlock(&w.lock);
}

static int setup(void **state)
{
	struct emu_gpio_config gc = { .chip_name = "gpiochip0", .label = "emu-gpio",
				      .nlines = 16, .on_change = on_change };
	struct errbuf eb = { { 0 } };

	(void)state;
	bed = emu_bed_new(EMU_BED_LOCAL, &eb);
	if (!bed) {
		printf("emu bed: %s\n", eb.msg);
		return -1;
	}
	chip = emu_gpio_new(bed, &gc, &eb);
	if (!chip) {
		printf("emu gpio: %s\n", eb.msg);
		return -1;
	}
	/* Inputs at rest: home not reached (active low: 1), e-stop chain
	 * closed (1), button released (active low: 1). */
	emu_gpio_set(chip, 3, 1, 0);
	emu_gpio_set(chip, 4, 1, 0);
	emu_gpio_set(chip, 5, 1, 0);
	return pinmap_load("board/boards/emu.conf", &pm, &eb) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	emu_bed_free(bed);
	return 0;
}

static void test_levels_and_active_low(void **state)
{
	struct errbuf eb = { { 0 } };
	struct gpio *g;

	(void)state;
	g = gpio_gpiod_open(&pm, "itest", &eb);
	if (!g)
		printf("%s\n", eb.msg);
	assert_non_null(g);
	/* Outputs start deasserted: nENABLE high (driver off), LEDs off. */
	assert_int_equal(emu_gpio_get(chip, 2), 1);
	assert_int_equal(emu_gpio_get(chip, 6), 0);
	assert_int_equal(gpio_set(g, PIN_ENABLE, 1), 0);
	assert_int_equal(emu_gpio_get(chip, 2), 0);
	assert_int_equal(gpio_set(g, PIN_LED_FAULT, 1), 0);
	assert_int_equal(emu_gpio_get(chip, 8), 1);
	assert_int_equal(gpio_get(g, PIN_ENABLE), 1);
	/* Inputs: initial levels read, then tracked from edges. */
	assert_int_equal(gpio_get(g, PIN_HOME), 0);
	assert_int_equal(gpio_get(g, PIN_ESTOP), 1);
	assert_int_equal(gpio_get(g, PIN_SCAN_BUTTON), 0);
	gpio_set(g, PIN_ENABLE, 0);
	gpio_set(g, PIN_LED_FAULT, 0);
	gpio_close(g);
	printf("checked: nENABLE physical 1->0 for asserted, LED physical = logical, inputs "
	       "home=0 estop=1 button=0 at rest\n");
}

static void test_input_edges(void **state)
{
	struct errbuf eb = { { 0 } };
	struct gpio *g = gpio_gpiod_open(&pm, "itest", &eb);
	struct gpio_event ev;
	struct pollfd pfd;
	int64_t t0;

	(void)state;
	assert_non_null(g);
	pfd.fd = gpio_event_fd(g, PIN_SCAN_BUTTON);
	pfd.events = POLLIN;
	assert_true(pfd.fd >= 0);
	assert_int_equal(gpio_event_read(g, PIN_SCAN_BUTTON, &ev), -EAGAIN);
	t0 = emu_now_ns();
	emu_gpio_set(chip, 5, 0, 0);	/* pressed (active low) */
	assert_int_equal(poll(&pfd, 1, 1000), 1);
	assert_int_equal(gpio_event_read(g, PIN_SCAN_BUTTON, &ev), 0);
	assert_int_equal(ev.asserted, 1);
	assert_true(ev.t_ns >= t0);
	assert_int_equal(gpio_get(g, PIN_SCAN_BUTTON), 1);
	emu_gpio_set(chip, 5, 1, 0);
	assert_int_equal(poll(&pfd, 1, 1000), 1);
	assert_int_equal(gpio_event_read(g, PIN_SCAN_BUTTON, &ev), 0);
	assert_int_equal(ev.asserted, 0);
	printf("checked: button press/release -> logical edges 1 then 0, %.3f ms after the "
	       "drive\n", (ev.t_ns - t0) / 1e6);
	gpio_close(g);
}

static void test_bad_line_and_chip(void **state)
{
	struct errbuf eb = { { 0 } };
	struct pinmap bad = pm;

	(void)state;
	bad.line[PIN_LED_FAULT] = 40;
	assert_null(gpio_gpiod_open(&bad, "itest", &eb));
	assert_non_null(strstr(eb.msg, "board/boards/emu.conf:"));
	assert_non_null(strstr(eb.msg, "led_fault: line 40 does not exist"));
	printf("checked: \"%s\"\n", eb.msg);
	bad = pm;
	snprintf(bad.gpiochip, sizeof(bad.gpiochip), "/dev/gpiochip7");
	assert_null(gpio_gpiod_open(&bad, "itest", &eb));
	assert_non_null(strstr(eb.msg, "cannot open GPIO chip '/dev/gpiochip7'"));
	printf("checked: \"%s\"\n", eb.msg);
}

static void test_motor_exact_steps_and_timeline(void **state)
{
	struct errbuf eb = { { 0 } };
	struct gpio *g = gpio_gpiod_open(&pm, "itest", &eb);
	struct motor *m;
	struct timeline *tl = timeline_new(1000);
	struct motor_result r;
	struct timeline_point a, b;
	struct pollfd pfd;
	int steps;

	(void)state;
	assert_non_null(g);
	m = motor_new(g, 0, &eb);
	assert_non_null(m);
	assert_int_equal(motor_move(m, 200, 800, 4000, tl), -EPERM);	/* driver off */
	assert_int_equal(motor_enable(m, true), 0);
	pthread_mutex_lock(&w.lock);
	w.steps = 0;
	pthread_mutex_unlock(&w.lock);
	assert_int_equal(motor_move(m, 200, 800, 4000, tl), 0);
	assert_int_equal(motor_move(m, 10, 800, 4000, tl), -EBUSY);
	pfd.fd = motor_done_fd(m);
	pfd.events = POLLIN;
	assert_int_equal(poll(&pfd, 1, 10000), 1);
	assert_int_equal(motor_result(m, &r), 0);
	pthread_mutex_lock(&w.lock);
	steps = w.steps;
	pthread_mutex_unlock(&w.lock);
	assert_int_equal(r.end, MOTOR_END_COMPLETE);
	assert_int_equal(r.steps, 200);
	assert_int_equal(steps, 200);
	assert_int_equal(motor_position(m), 200);
	/* start point + one point per step + end point */
	assert_int_equal(timeline_count(tl), 202);
	timeline_get(tl, 1, &a);
	timeline_get(tl, 200, &b);
	assert_int_equal(a.step, 1);
	assert_int_equal(b.step, 200);
	printf("checked: 200-step move -> %d STEP pulses seen by the chip, position %lld, "
	       "%zu timeline points, %.1f ms, %lld late steps (worst %.2f ms; emulated ioctls)\n",
	       steps, (long long)motor_position(m), timeline_count(tl),
	       (r.end_ns - r.start_ns) / 1e6, (long long)r.late_steps, r.max_late_ns / 1e6);
	/* Backwards with a stop request half-way: decelerates, ends early. */
	pthread_mutex_lock(&w.lock);
	w.steps = 0;
	pthread_mutex_unlock(&w.lock);
	assert_int_equal(motor_move(m, -400, 800, 4000, NULL), 0);
	usleep(150000);
	motor_stop(m);
	assert_int_equal(poll(&pfd, 1, 10000), 1);
	assert_int_equal(motor_result(m, &r), 0);
	assert_int_equal(r.end, MOTOR_END_STOPPED);
	assert_true(r.steps < 400);
	assert_int_equal(motor_position(m), 200 - r.steps);
	assert_int_equal(emu_gpio_get(chip, 1), 1);	/* DIR set for negative */
	printf("checked: stop request after 150 ms -> stopped after %lld of 400 steps, "
	       "position %lld\n", (long long)r.steps, (long long)motor_position(m));
	{
		/* The stop's timing as the chip saw it, from kinematics rather
		 * than firmware/profile.c: standing still on the last step at
		 * 4000 steps/s^2, the last j steps take sqrt(2 j / a) s; within
		 * 10 % + 3 ms (emulated ioctls; two edge times per figure). */
		static const int span[] = { 1, 4, 16 };

		pthread_mutex_lock(&w.lock);
		steps = w.steps;
		pthread_mutex_unlock(&w.lock);
		assert_int_equal(steps, r.steps);
		assert_true(steps > 16 && steps <= WATCH_EDGES);
		for (size_t i = 0; i < sizeof(span) / sizeof(span[0]); i++) {
			double got = (w.step_ns[steps - 1] - w.step_ns[steps - 1 - span[i]]) / 1e9;
			double want = sqrt(2.0 * span[i] / 4000.0);
			printf("checked: the chip saw the last %d steps of the stop in %.1f ms "
			       "(kinematics %.1f ms +- 10 %% + 3 ms)\n", span[i], got * 1e3, want * 1e3);
			assert_true(fabs(got - want) <= 0.1 * want + 0.003);
		}
	}
	motor_free(m);
	assert_int_equal(emu_gpio_get(chip, 2), 1);	/* driver off after free */
	timeline_free(tl);
	gpio_close(g);
}

static void test_estop_disables_driver_from_edge(void **state)
{
	struct errbuf eb = { { 0 } };
	struct gpio *g = gpio_gpiod_open(&pm, "itest", &eb);
	struct estop_watch ew = { .quit_fd = -1, .notify_fd = -1 };
	struct motor *m;
	struct motor_result r;
	struct pollfd pfd;
	int64_t t_cut, latency = 0;

	(void)state;
	assert_non_null(g);
	m = motor_new(g, 0, &eb);
	assert_non_null(m);
	assert_int_equal(estop_start(&ew, g, m, &eb), 0);
	assert_int_equal(motor_enable(m, true), 0);
	assert_int_equal(motor_move(m, 100000, 1000, 5000, NULL), 0);
	usleep(100000);
	pthread_mutex_lock(&w.lock);
	w.enable_off_ns = 0;
	pthread_mutex_unlock(&w.lock);
	t_cut = emu_now_ns();
	emu_gpio_set(chip, 4, 0, t_cut);	/* chain opens */
	for (int i = 0; i < 1000; i++) {
		pthread_mutex_lock(&w.lock);
		latency = w.enable_off_ns ? w.enable_off_ns - t_cut : 0;
		pthread_mutex_unlock(&w.lock);
		if (latency)
			break;
		usleep(1000);
	}
	assert_true(latency > 0);
	assert_int_equal(emu_gpio_get(chip, 2), 1);
	pfd.fd = motor_done_fd(m);
	pfd.events = POLLIN;
	assert_int_equal(poll(&pfd, 1, 5000), 1);
	assert_int_equal(motor_result(m, &r), 0);
	assert_int_equal(r.end, MOTOR_END_HALTED);
	assert_true(motor_estop_open(m));
	assert_int_equal(motor_enable(m, true), -EPERM);	/* interlocked */
	assert_int_equal(emu_gpio_get(chip, 2), 1);
	pfd.fd = ew.notify_fd;
	assert_int_equal(poll(&pfd, 1, 1000), 1);
	printf("checked: e-stop edge -> nENABLE inactive after %.3f ms (limit 5 ms), move "
	       "halted after %lld steps, enable refused while open\n", latency / 1e6,
	       (long long)r.steps);
	assert_true(latency < 5000000);
	emu_gpio_set(chip, 4, 1, 0);	/* chain closes again */
	usleep(20000);
	motor_estop(m, false);
	assert_int_equal(motor_enable(m, true), 0);
	estop_stop(&ew);
	motor_free(m);
	gpio_close(g);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_levels_and_active_low),
		cmocka_unit_test(test_input_edges),
		cmocka_unit_test(test_bad_line_and_chip),
		cmocka_unit_test(test_motor_exact_steps_and_timeline),
		cmocka_unit_test(test_estop_disables_driver_from_edge),
	};
	return cmocka_run_group_tests_name("itest_gpio", tests, setup, teardown);
}
