/* test_pairing.c - the pairing window state machine with our Noise XX: the
 * whole exchange, no button (timeout), a second host (abort), a closed or
 * expired window, a forged message, a full allow-list, a man in the middle
 * (caught only by the fingerprint the host user compares), the pin rule. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "common/identity.h"
#include "common/pairing.h"

#define S 1000000000LL

struct world {
	struct noise_keypair station, host;
	struct keylist allow;
	struct pair_station ps;
};

static void world_init(struct world *w)
{
	memset(w, 0, sizeof(*w));
	assert_int_equal(noise_keypair_generate(&w->station), 0);
	assert_int_equal(noise_keypair_generate(&w->host), 0);
	pair_station_init(&w->ps, &w->station, &w->allow);
}

/* Host `peer` runs the handshake up to CONFIRM; returns the host state. */
static void handshake(struct world *w, struct pair_host *ph, uint32_t peer, int64_t t)
{
	uint8_t m[256], r[256];
	size_t n, rn;

	assert_int_equal(pair_host_start(ph, &w->host, m, sizeof(m), &n), 0);
	assert_int_equal(pair_station_input(&w->ps, peer, m, n, t, r, sizeof(r), &rn), 1);
	assert_int_equal(pair_host_input(ph, r, rn, m, sizeof(m), &n), 0);
	assert_int_equal(pair_station_input(&w->ps, peer, m, n, t + 1, r, sizeof(r), &rn), 0);
}

static void test_pairing_happy_path(void **state)
{
	struct world w;
	struct pair_host ph;
	struct keylist pins;
	uint8_t rec[64];
	size_t n;
	char shown[IDENTITY_FPR_LEN], label[IDENTITY_FPR_LEN];

	(void)state;
	world_init(&w);
	pair_station_open(&w.ps, 0);
	assert_int_equal(w.ps.state, PAIR_OPEN);
	handshake(&w, &ph, 7, 5 * S);
	assert_int_equal(w.ps.state, PAIR_CONFIRM);
	assert_int_equal(w.allow.n, 0);	/* nothing before the operator's press */
	identity_fingerprint(ph.station_key, shown);
	identity_fingerprint(w.station.pub, label);
	assert_string_equal(shown, label);
	assert_int_equal(pair_station_button(&w.ps, "user@host", 20 * S, rec, sizeof(rec), &n), 1);
	assert_int_equal(w.ps.state, PAIR_PAIRED);
	assert_int_equal(w.allow.n, 1);
	assert_int_equal(keylist_find_key(&w.allow, w.host.pub), 0);
	rec[3] ^= 1;	/* a flipped "paired" record is not taken as success */
	assert_int_equal(pair_host_result(&ph, rec, n), -EBADMSG);
	assert_int_equal(ph.done, 0);
	rec[3] ^= 1;
	assert_int_equal(pair_host_result(&ph, rec, n), 0);
	assert_int_equal(ph.done, 1);
	memset(&pins, 0, sizeof(pins));
	assert_int_equal(pair_host_check_pin(&pins, "station-a", ph.station_key), 0);
	assert_int_equal(keylist_add(&pins, ph.station_key, "station-a"), 0);
	assert_int_equal(pair_host_check_pin(&pins, "station-a", ph.station_key), 0);
	assert_int_equal(pair_host_check_pin(&pins, "station-a", w.host.pub), -EKEYREJECTED);
	pair_host_free(&ph);
	pair_station_free(&w.ps);
	printf("checked: window opened, XX, host shows %s = the station's label, allow-list empty "
	       "until the press, then the host key on it and the host told 'paired' (a flipped record refused); the pin "
	       "refuses another key under the same name (EKEYREJECTED)\n", shown);
}

static void test_no_press_second_host_closed_window(void **state)
{
	struct world w;
	struct pair_host a, b;
	uint8_t m[256], r[256], rec[64];
	size_t n, rn;

	(void)state;
	/* no operator press: the window ends, a late press does nothing */
	world_init(&w);
	pair_station_open(&w.ps, 0);
	handshake(&w, &a, 1, 1 * S);
	pair_station_tick(&w.ps, 60 * S);
	assert_int_equal(w.ps.state, PAIR_TIMEOUT);
	assert_non_null(strstr(w.ps.reason, "did not press"));
	assert_int_equal(pair_station_button(&w.ps, "late", 61 * S, rec, sizeof(rec), &n), 0);
	assert_int_equal(w.allow.n, 0);
	pair_host_free(&a);
	/* a second host during the handshake aborts the window for both */
	pair_station_open(&w.ps, 100 * S);
	assert_int_equal(pair_host_start(&a, &w.host, m, sizeof(m), &n), 0);
	assert_int_equal(pair_station_input(&w.ps, 1, m, n, 101 * S, r, sizeof(r), &rn), 1);
	assert_int_equal(pair_host_start(&b, &w.host, m, sizeof(m), &n), 0);
	assert_int_equal(pair_station_input(&w.ps, 2, m, n, 102 * S, r, sizeof(r), &rn), -EBUSY);
	assert_int_equal(w.ps.state, PAIR_ABORTED);
	assert_non_null(strstr(w.ps.reason, "second host"));
	assert_int_equal(pair_station_input(&w.ps, 1, m, n, 103 * S, r, sizeof(r), &rn), -EACCES);
	assert_int_equal(pair_station_button(&w.ps, "x", 104 * S, rec, sizeof(rec), &n), 0);
	assert_int_equal(w.allow.n, 0);
	pair_host_free(&a);
	pair_host_free(&b);
	/* no window, or an expired one: refused */
	pair_station_free(&w.ps);
	pair_station_init(&w.ps, &w.station, &w.allow);
	assert_int_equal(pair_host_start(&a, &w.host, m, sizeof(m), &n), 0);
	assert_int_equal(pair_station_input(&w.ps, 1, m, n, 0, r, sizeof(r), &rn), -EACCES);
	pair_station_open(&w.ps, 0);
	assert_int_equal(pair_station_input(&w.ps, 1, m, n, PAIR_WINDOW_NS, r, sizeof(r), &rn),
			 -EACCES);
	pair_host_free(&a);
	pair_station_free(&w.ps);
	printf("checked: no press -> TIMEOUT at 60 s and a late press adds nothing; a second host "
	       "-> EBUSY, window ABORTED, the first host refused after; no window or an expired "
	       "one -> EACCES; the allow-list stays empty throughout\n");
}

static void test_forged_full_and_mitm(void **state)
{
	struct world w;
	struct pair_host ph, mh;
	struct noise_keypair mitm;
	uint8_t m[256], r[256], rec[64], m2[256];
	size_t n, rn, n2;
	char shown[IDENTITY_FPR_LEN], label[IDENTITY_FPR_LEN];
	int rc;

	(void)state;
	/* a forged message 2 aborts */
	world_init(&w);
	pair_station_open(&w.ps, 0);
	assert_int_equal(pair_host_start(&ph, &w.host, m, sizeof(m), &n), 0);
	assert_int_equal(pair_station_input(&w.ps, 1, m, n, 1, r, sizeof(r), &rn), 1);
	assert_int_equal(pair_host_input(&ph, r, rn, m, sizeof(m), &n), 0);
	m[40] ^= 4;
	assert_int_equal(pair_station_input(&w.ps, 1, m, n, 2, r, sizeof(r), &rn), -EBADMSG);
	assert_int_equal(w.ps.state, PAIR_ABORTED);
	pair_host_free(&ph);
	/* a full allow-list refuses at the press */
	for (int i = 0; w.allow.n < KEYLIST_MAX; i++) {
		uint8_t k[32];
		char name[16];

		memset(k, i + 1, sizeof(k));
		snprintf(name, sizeof(name), "h%d", i);
		assert_int_equal(keylist_add(&w.allow, k, name), 0);
	}
	pair_station_open(&w.ps, 0);
	handshake(&w, &ph, 1, 1);
	rc = pair_station_button(&w.ps, "new", 2, rec, sizeof(rec), &n);
	assert_int_equal(rc, -ENOSPC);
	assert_non_null(strstr(w.ps.reason, "allow-list is full"));
	assert_int_equal(keylist_find_key(&w.allow, w.host.pub), -1);
	pair_host_free(&ph);
	pair_station_free(&w.ps);
	/* a man in the middle with its own key: XX completes on both sides, but
	 * the host shows the MITM's fingerprint, not the label's */
	memset(&w.allow, 0, sizeof(w.allow));
	assert_int_equal(noise_keypair_generate(&mitm), 0);
	pair_station_open(&w.ps, 0);
	assert_int_equal(pair_host_start(&ph, &w.host, m, sizeof(m), &n), 0);	/* host -> mitm */
	assert_int_equal(pair_host_start(&mh, &mitm, m2, sizeof(m2), &n2), 0);	/* mitm -> station */
	assert_int_equal(pair_station_input(&w.ps, 9, m2, n2, 1, r, sizeof(r), &rn), 1);
	assert_int_equal(pair_host_input(&mh, r, rn, m2, sizeof(m2), &n2), 0);
	assert_int_equal(pair_station_input(&w.ps, 9, m2, n2, 2, r, sizeof(r), &rn), 0);
	{
		struct pair_station fake;
		struct keylist fl;

		memset(&fl, 0, sizeof(fl));
		pair_station_init(&fake, &mitm, &fl);	/* the MITM plays station to the host */
		pair_station_open(&fake, 0);
		assert_int_equal(pair_station_input(&fake, 1, m, n, 1, r, sizeof(r), &rn), 1);
		assert_int_equal(pair_host_input(&ph, r, rn, m, sizeof(m), &n), 0);
		assert_int_equal(pair_station_input(&fake, 1, m, n, 2, r, sizeof(r), &rn), 0);
		pair_station_free(&fake);
	}
	identity_fingerprint(ph.station_key, shown);
	identity_fingerprint(w.station.pub, label);
	assert_string_not_equal(shown, label);
	assert_memory_equal(w.ps.host_key, mitm.pub, 32);	/* the station would pair the MITM */
	pair_host_free(&ph);
	pair_host_free(&mh);
	pair_station_free(&w.ps);
	printf("checked: a flipped message 2 -> EBADMSG, ABORTED; a full allow-list -> ENOSPC at "
	       "the press, host not added; a man in the middle completes XX but the host shows "
	       "%s, not the label's %s: the fingerprint comparison is what stops it\n", shown, label);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_pairing_happy_path),
		cmocka_unit_test(test_no_press_second_host_closed_window),
		cmocka_unit_test(test_forged_full_and_mitm),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
