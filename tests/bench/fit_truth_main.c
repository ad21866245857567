/* fit_truth_main.c - `fit_truth`: makes one emulated subject of known
 * geometry into a directory (mesh, landmark texture, the perfect station's
 * scan and metadata, the landmarks' true positions and texture pixels, and
 * correspondence files for scanfit). */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <cjson/cJSON.h>

#include "common/sha256.h"
#include "host/mesh/mesh_io.h"
#include "tests/support/emu_run.h"
#include "tests/support/fit_truth.h"
#include "tests/support/fit_truth_portrait.h"

#define EMU_SCAN_TIMEOUT_S 120	/* boot, homing and one revolution */

#define EXIT_SKIP 77	/* the ICT data is absent: nothing was made */
#define CHECK_MIN_DOTS 40	/* isolated dots a check needs */

static void usage(FILE *f)
{
	fprintf(f,
		"fit_truth - make one emulated subject with known landmarks (the fit's truth)\n"
		"\n"
		"SYNOPSIS\n"
		"    fit_truth --kind headgen|ict --seed N --out DIR [--shared DIR] [--columns N]\n"
		"              [--scan expected|emulator] [--portrait IMAGE --portrait-points F]\n"
		"              [--yaw DEG]\n"
		"    fit_truth --check DIR [--texture T] [--tolerance PX] [--verbose]\n"
		"\n"
		"    Writes into DIR (created if needed):\n"
		"      subject.obj   the subject mesh (cm, +Y up, face +Z, per-corner UVs):\n"
		"                    headgen: the generated head with every proportion the\n"
		"                    default's times a factor in [0.88, 1.12] drawn from N;\n"
		"                    ict: ICT-FaceKit generic + sum_k w_k (identity_k - generic),\n"
		"                    k = 0..9, w_k ~ N(0, 1) drawn from N, without the\n"
		"                    rendering aids (eye occlusion shells, eyelashes, lacrimal\n"
		"                    fluid, eye blend) that would be opaque to the camera\n"
		"      subject.png   its texture: skin, a green dot of radius %.1f mm around each\n"
		"                    of the 68 landmarks, dark lines along the eye and lip contours\n"
		"      texture.png   the perfect station's 360-degree scan of it (board/emu's\n"
		"                    expected texture, default emulator station: camera 500 mm\n"
		"                    from the axis, 1200 mm high, f 2.5 mm, 6 um pitch, 320 x 240,\n"
		"                    slit 159+2; N columns x 240 rows)\n"
		"      scan.json     its metadata (common/scanmeta.h) as the station writes it\n"
		"      truth.json    per landmark: vertex, world position (mm, station frame, z\n"
		"                    up on the axis), arm angle, texture pixel (x, y), visible\n"
		"      corr68.json   scanfit correspondences: every visible landmark at its truth\n"
		"      corr34.json   the same for the even landmark ids only\n"
		"      oracle.obj    the subject with the station's projection of each vertex as\n"
		"                    its UV: a perfect fit (fit_eval gives it ~0 mm, ~0 px)\n"
		"\n"
		"    --check finds each isolated visible landmark's dot in T (default\n"
		"    DIR/texture.png; e.g. a real emulator scan of DIR/subject.obj wearing\n"
		"    DIR/subject.png) near its truth pixel and prints the offsets; exit 0 if at\n"
		"    least %d dots were checked and every one is within PX (default 1.0) px;\n"
		"    --verbose lists every dot checked.\n"
		"\n"
		"OPTIONS\n"
		"    --kind K        headgen or ict\n"
		"    --seed N        the subject's seed (0..4294967295)\n"
		"    --out DIR       output directory\n"
		"    --shared DIR    directory holding data/ict-facekit (default $SHARED_DIR,\n"
		"                    else ../shared)\n"
		"    --columns N     scan columns per revolution (default %d)\n"
		"    --scan S        expected (default): the perfect station's texture;\n"
		"                    emulator: the real daemon on scanstation-emu scans the\n"
		"                    subject (from $BUILDDIR, default build/; ~10 s):\n"
		"                    texture.png and scan.json are what the station stored, the\n"
		"                    perfect scan goes to texture_expected.png and\n"
		"                    scan_expected.json\n"
		"    --portrait IMAGE  the subject wears this face photo instead of dots: warped\n"
		"                    (thin-plate spline) so that the 68 points of F fall on\n"
		"                    the mesh's 68 landmark vertices\n"
		"    --portrait-points F  the photo's 68 points (photo pixels): a correspondence\n"
		"                    file {\"correspondences\": [{\"landmark\", \"x\", \"y\"}...]}\n"
		"                    (e.g. scanfit landmarks --no-meta IMAGE --out F)\n"
		"    --yaw DEG       the seated subject turned by DEG (-45..45; + toward its left)\n"
		"    --check DIR     check DIR's truth against a scan's dots (see above)\n"
		"    --texture T     the scan to check (default DIR/texture.png)\n"
		"    --tolerance PX  largest dot offset accepted (default 1.0)\n"
		"    --verbose       list every dot checked\n"
		"    -h, --help      this text\n"
		"\n"
		"EXIT STATUS\n"
		"    0 done, 2 bad usage, 1 failure, %d the ICT data is absent (skipped)\n",
		FIT_TRUTH_DOT_MM, CHECK_MIN_DOTS, FIT_TRUTH_COLUMNS, EXIT_SKIP);
}

static int write_text(const char *dir, const char *name, const char *text)
{
	char path[4096];

	snprintf(path, sizeof(path), "%s/%s", dir, name);
	FILE *f = fopen(path, "w");
	if (!f || fputs(text, f) < 0 || fputc('\n', f) < 0) {
		fprintf(stderr, "fit_truth: %s: %s\n", path, strerror(errno));
		if (f)
			fclose(f);
		return -EIO;
	}
	return fclose(f) ? -EIO : 0;
}

static int write_json(const char *dir, const char *name, cJSON *j)
{
	char *s = cJSON_Print(j);
	int rc = s ? write_text(dir, name, s) : -ENOMEM;

	free(s);
	return rc;
}

static cJSON *vec3(const double v[3])
{
	return cJSON_CreateDoubleArray(v, 3);
}

static cJSON *corr_json(const struct fit_truth_landmark *l, int step)
{
	cJSON *j = cJSON_CreateObject(), *a = cJSON_AddArrayToObject(j, "correspondences");

	for (int i = 0; i < ANNOT_LANDMARKS; i += step) {
		if (!l[i].visible)
			continue;
		cJSON *c = cJSON_CreateObject();
		cJSON_AddNumberToObject(c, "landmark", i);
		cJSON_AddNumberToObject(c, "x", l[i].px);
		cJSON_AddNumberToObject(c, "y", l[i].py);
		cJSON_AddItemToArray(a, c);
	}
	return j;
}

static cJSON *truth_json(const struct fit_truth_subject *s, const struct scan_meta *m,
			 const struct fit_truth_landmark *l)
{
	cJSON *j = cJSON_CreateObject(), *f, *a;

	cJSON_AddStringToObject(j, "kind", s->kind == FIT_TRUTH_ICT ? "ict" : "headgen");
	cJSON_AddNumberToObject(j, "seed", s->seed);
	f = cJSON_AddObjectToObject(j, s->kind == FIT_TRUTH_ICT ? "identity_weights"
								 : "headgen_factors");
	for (int i = 0; i < s->nfactors; i++)
		cJSON_AddNumberToObject(f, s->factor_names[i], s->factors[i]);
	cJSON_AddNumberToObject(j, "unit_mm", s->mesh.unit_mm);
	cJSON_AddNumberToObject(j, "centre_z_mm", m->camera.height_mm);
	cJSON_AddStringToObject(j, "frame", "station: mm, z up on the arm's axis, angle 0 = +x "
				"(the face), model (X, Y, Z) -> world (Z, X, Y) about the mesh's "
				"bounding-box centre at centre_z_mm");
	cJSON_AddStringToObject(j, "pixels", "x right, y down, pixel (i, j) covers [i, i+1) x "
				"[j, j+1); column c centred at start_deg + (c + 0.5) deg_per_column");
	a = cJSON_AddArrayToObject(j, "landmarks");
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		cJSON *e = cJSON_CreateObject();
		cJSON_AddNumberToObject(e, "landmark", i);
		cJSON_AddNumberToObject(e, "vertex", s->landmarks[i]);
		cJSON_AddItemToObject(e, "world_mm", vec3(l[i].world));
		double mp[3];
		for (int k = 0; k < 3; k++)
			mp[k] = s->mesh.pos[3 * (size_t)s->landmarks[i] + k];
		cJSON_AddItemToObject(e, "model", vec3(mp));
		cJSON_AddNumberToObject(e, "theta_deg", l[i].theta_deg);
		cJSON_AddNumberToObject(e, "sensor_row", l[i].sensor_row);
		cJSON_AddNumberToObject(e, "x", l[i].px);
		cJSON_AddNumberToObject(e, "y", l[i].py);
		cJSON_AddBoolToObject(e, "visible", l[i].visible);
		if (isfinite(l[i].hit_gap_mm))
			cJSON_AddNumberToObject(e, "hit_gap_mm", l[i].hit_gap_mm);
		cJSON_AddItemToArray(a, e);
	}
	return j;
}

/* --scan emulator: the real daemon on the emulated station scans the
 * subject (button pressed at 1 s); its stored texture and metadata are
 * returned as the station wrote them (json: its metadata file's text). */
static int emulator_scan(const char *obj, const char *png, unsigned long columns,
			 struct scan_meta *m, struct image *tex, char **json)
{
	char cols[32], prog[512], names[4][64], path[600];
	struct emu_run r;
	struct errbuf eb = { { 0 } };
	size_t len;
	int rc;

	if (!emu_run_program("scanstation-emu", prog, sizeof(prog)) ||
	    !emu_run_program("scanstationd", prog, sizeof(prog))) {
		fprintf(stderr, "fit_truth: --scan emulator needs scanstation-emu and scanstationd "
			"in $BUILDDIR (default build/): run from the source tree after make\n");
		return -ENOENT;
	}
	snprintf(cols, sizeof(cols), "%lu", columns);
	const char *args[] = { "--subject", obj, "--subject-texture", png, "--columns-per-rev",
			       cols, "--button-at", "1.0", NULL };
	if ((rc = emu_run_start(&r, NULL, args))) {
		fprintf(stderr, "fit_truth: cannot start the emulator: %s\n", strerror(-rc));
		return rc;
	}
	fprintf(stderr, "fit_truth: the emulated station scans the subject...\n");
	bool done = emu_run_wait_log(&r, "state: stitching -> done", EMU_SCAN_TIMEOUT_S);
	emu_run_stop(&r);
	rc = -EIO;
	if (!done)
		fprintf(stderr, "fit_truth: the emulator's scan did not complete (daemon log %s)\n",
			r.log);
	else if (emu_list_scans(r.store, names, 4) != 1 ||
		 emu_load_scan(r.store, names[0], m, tex))
		fprintf(stderr, "fit_truth: no readable scan in the emulator's store %s\n", r.store);
	else if (snprintf(path, sizeof(path), "%s/%s.json", r.store, names[0]) > 0 &&
		 !mesh_io_read_file(path, SCANMETA_JSON_MAX, json, &len, &eb))
		rc = 0;
	else
		fprintf(stderr, "fit_truth: %s\n", eb.msg);
	emu_run_free(&r);
	return rc;
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return (x > y) - (x < y);
}

/* --check: the dots of T against DIR/truth.json. */
static int check_dots(const char *dir, const char *texture, double tol, bool verbose)
{
	char path[4096], tpath[4096];
	struct errbuf eb = { { 0 } };
	struct image tex = { 0 };
	struct fit_truth_landmark lm[ANNOT_LANDMARKS];
	struct fit_truth_dot dots[ANNOT_LANDMARKS];
	char *buf = NULL;
	size_t len;
	int n = 0, rc = 1;

	memset(lm, 0, sizeof(lm));
	snprintf(path, sizeof(path), "%s/truth.json", dir);
	snprintf(tpath, sizeof(tpath), "%s/texture.png", dir);
	if (!texture)
		texture = tpath;
	if (mesh_io_read_file(path, 1 << 24, &buf, &len, &eb) || image_load(texture, &tex, &eb)) {
		fprintf(stderr, "fit_truth: %s\n", eb.msg);
		free(buf);
		return 1;
	}
	cJSON *j = cJSON_ParseWithLength(buf, len), *e;
	free(buf);
	cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(j, "landmarks")) {
		const cJSON *x = cJSON_GetObjectItemCaseSensitive(e, "x");
		const cJSON *y = cJSON_GetObjectItemCaseSensitive(e, "y");
		if (n >= ANNOT_LANDMARKS || !cJSON_IsNumber(x) || !cJSON_IsNumber(y))
			break;
		lm[n].px = x->valuedouble;
		lm[n].py = y->valuedouble;
		lm[n].visible = cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(e, "visible"));
		n++;
	}
	cJSON_Delete(j);
	if (n != ANNOT_LANDMARKS) {
		fprintf(stderr, "fit_truth: %s: not 68 landmarks with x, y\n", path);
		image_free(&tex);
		return 1;
	}
	int k = fit_truth_check_dots(&tex, (unsigned)tex.width, lm, dots), m = 0, worst = -1;
	double errs[ANNOT_LANDMARKS], dx = 0, dy = 0;
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		if (!dots[i].checked)
			continue;
		if (verbose)
			printf("landmark %2d: truth (%.2f, %.2f), dot (%.2f, %.2f), %.3f px, weight %.1f\n",
			       i, lm[i].px, lm[i].py, dots[i].cx, dots[i].cy, dots[i].err_px,
			       dots[i].weight);
		if (worst < 0 || dots[i].err_px > dots[worst].err_px)
			worst = i;
		errs[m++] = dots[i].err_px;
		if (isfinite(dots[i].err_px)) {
			double ddx = dots[i].cx - lm[i].px;
			ddx -= tex.width * round(ddx / tex.width);
			dx += ddx / k;
			dy += (dots[i].cy - lm[i].py) / k;
		}
	}
	qsort(errs, m, sizeof(double), cmp_double);
	if (m) {
		printf("fit_truth: %s: %d isolated dots, offset from the truth %.3f px median, "
		       "%.3f px max (landmark %d), mean (%+.3f, %+.3f) px\n", texture, k,
		       errs[m / 2], errs[m - 1], worst, dx, dy);
		rc = k >= CHECK_MIN_DOTS && errs[m - 1] <= tol ? 0 : 1;
	} else {
		printf("fit_truth: %s: no isolated dot to check\n", texture);
	}
	image_free(&tex);
	return rc;
}

/* --portrait: the photo and its points (a correspondence file) -> tex. */
static int paint_portrait(const struct fit_truth_subject *s, const char *photo_path,
			  const char *pts_path, struct image *tex)
{
	struct errbuf eb = { { 0 } };
	struct image photo = { 0 };
	double pts[ANNOT_LANDMARKS][2];
	int seen[ANNOT_LANDMARKS] = { 0 }, n = 0, rc;
	char *buf = NULL;
	size_t len;
	const cJSON *e;

	if (image_load(photo_path, &photo, &eb) || mesh_io_read_file(pts_path, 1 << 24, &buf, &len, &eb)) {
		fprintf(stderr, "fit_truth: %s\n", eb.msg);
		image_free(&photo);
		return -EIO;
	}
	cJSON *j = cJSON_ParseWithLength(buf, len);
	free(buf);
	cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(j, "correspondences")) {
		const cJSON *l = cJSON_GetObjectItemCaseSensitive(e, "landmark");
		const cJSON *x = cJSON_GetObjectItemCaseSensitive(e, "x");
		const cJSON *y = cJSON_GetObjectItemCaseSensitive(e, "y");
		if (!cJSON_IsNumber(l) || !cJSON_IsNumber(x) || !cJSON_IsNumber(y) ||
		    l->valueint < 0 || l->valueint >= ANNOT_LANDMARKS || seen[l->valueint])
			continue;
		pts[l->valueint][0] = x->valuedouble;
		pts[l->valueint][1] = y->valuedouble;
		seen[l->valueint] = 1;
		n++;
	}
	cJSON_Delete(j);
	if (n != ANNOT_LANDMARKS) {
		fprintf(stderr, "fit_truth: %s: %d of the 68 landmarks (all needed)\n", pts_path, n);
		image_free(&photo);
		return -EINVAL;
	}
	rc = fit_truth_paint_portrait(s, &photo, pts, FIT_TRUTH_TEX_SIZE, tex);
	if (rc)
		fprintf(stderr, "fit_truth: %s: cannot warp the photo onto the subject: %s\n",
			photo_path, strerror(-rc));
	image_free(&photo);
	return rc;
}

int main(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "kind", required_argument, NULL, 'k' }, { "seed", required_argument, NULL, 's' },
		{ "out", required_argument, NULL, 'o' }, { "shared", required_argument, NULL, 'S' },
		{ "columns", required_argument, NULL, 'c' }, { "help", no_argument, NULL, 'h' },
		{ "check", required_argument, NULL, 'C' }, { "texture", required_argument, NULL, 'T' },
		{ "tolerance", required_argument, NULL, 'L' }, { "scan", required_argument, NULL, 'E' }, { "verbose", no_argument, NULL, 'v' },
		{ "portrait", required_argument, NULL, 'P' }, { "portrait-points", required_argument, NULL, 'Q' },
		{ "yaw", required_argument, NULL, 'Y' },
		{ 0 } };
	const char *portrait = NULL, *portrait_pts = NULL;
	double yaw = 0;
	const char *kind = NULL, *out = NULL, *shared = NULL, *check = NULL, *texture = NULL;
	double tol = 1.0;
	bool verbose = false, use_emu = false;
	unsigned long seed = 0, columns = FIT_TRUTH_COLUMNS;
	bool have_seed = false;
	char *end;
	int o;

	while ((o = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		switch (o) {
		case 'k': kind = optarg; break;
		case 'o': out = optarg; break;
		case 'S': shared = optarg; break;
		case 's':
			errno = 0;
			seed = strtoul(optarg, &end, 10);
			if (errno || *end || !*optarg || seed > 0xffffffffUL) {
				fprintf(stderr, "fit_truth: --seed %s: not a number 0..4294967295\n", optarg);
				return 2;
			}
			have_seed = true;
			break;
		case 'c':
			columns = strtoul(optarg, &end, 10);
			if (*end || columns < 64 || columns > 16384) {
				fprintf(stderr, "fit_truth: --columns %s: not a number 64..16384\n", optarg);
				return 2;
			}
			break;
		case 'C': check = optarg; break;
		case 'E':
			if (strcmp(optarg, "expected") && strcmp(optarg, "emulator")) {
				fprintf(stderr, "fit_truth: --scan %s: expected or emulator\n", optarg);
				return 2;
			}
			use_emu = !strcmp(optarg, "emulator");
			break;
		case 'v': verbose = true; break;
		case 'P': portrait = optarg; break;
		case 'Q': portrait_pts = optarg; break;
		case 'Y':
			yaw = strtod(optarg, &end);
			if (*end || !(yaw >= -45 && yaw <= 45)) {
				fprintf(stderr, "fit_truth: --yaw %s: not a number -45..45\n", optarg);
				return 2;
			}
			break;
		case 'T': texture = optarg; break;
		case 'L':
			tol = strtod(optarg, &end);
			if (*end || !(tol > 0)) {
				fprintf(stderr, "fit_truth: --tolerance %s: not a positive number\n", optarg);
				return 2;
			}
			break;
		case 'h': usage(stdout); return 0;
		default: usage(stderr); return 2;
		}
	}
	if (check && optind == argc)
		return check_dots(check, texture, tol, verbose);
	if (!kind || !out || !have_seed || optind != argc ||
	    (strcmp(kind, "headgen") && strcmp(kind, "ict"))) {
		fprintf(stderr, "fit_truth: need --kind headgen|ict, --seed N and --out DIR "
			"(fit_truth --help)\n");
		return 2;
	}
	if (!portrait != !portrait_pts) {
		fprintf(stderr, "fit_truth: --portrait and --portrait-points go together\n");
		return 2;
	}
	if (mkdir(out, 0755) && errno != EEXIST) {
		fprintf(stderr, "fit_truth: %s: %s\n", out, strerror(errno));
		return 1;
	}

	struct errbuf eb = { { 0 } };
	struct fit_truth_subject s;
	int rc = !strcmp(kind, "ict") ? fit_truth_subject_ict((unsigned)seed, shared, &s, &eb)
				      : fit_truth_subject_headgen((unsigned)seed, &s, &eb);
	if (rc == -ENOENT && !strcmp(kind, "ict")) {
		fprintf(stderr, "fit_truth: skipped: %s\n", eb.msg);
		return EXIT_SKIP;
	}
	if (rc) {
		fprintf(stderr, "fit_truth: %s subject %lu: %s\n", kind, seed, eb.msg);
		return 1;
	}

	char obj[4096], png[4096], scanpng[4096];
	snprintf(obj, sizeof(obj), "%s/subject.obj", out);
	snprintf(png, sizeof(png), "%s/subject.png", out);
	snprintf(scanpng, sizeof(scanpng), "%s/texture.png", out);
	struct image tex = { 0 }, scan = { 0 };
	struct emu_subject *subj = NULL;
	struct emu_optics op;
	struct emu_render_opts ro;
	struct scan_meta meta;
	struct fit_truth_landmark lm[ANNOT_LANDMARKS];
	uint8_t dig[SHA256_BYTES];
	char *mj = NULL;

	rc = -1;
	fprintf(stderr, "fit_truth: %s subject %lu: %u vertices, %u triangles\n", kind, seed,
		s.mesh.nverts, s.mesh.ntris);
	if (portrait) {
		if (paint_portrait(&s, portrait, portrait_pts, &tex))
			goto out;
	} else if (fit_truth_paint(&s, FIT_TRUTH_TEX_SIZE, &tex)) {
		goto out;
	}
	if (yaw != 0)
		fit_truth_turn(&s, yaw);
	if (fit_truth_write_obj(obj, &s.mesh, &eb) || image_save(png, &tex, &eb))
		goto out;
	subj = emu_subject_mesh_new(obj, png, 1200, &eb);
	if (!subj)
		goto out;
	fit_truth_station((unsigned)columns, &op, &ro, &meta);
	fprintf(stderr, "fit_truth: scanning %lu x %u...\n", columns, op.height);
	if (emu_expected_texture(subj, &op, &ro, meta.columns, meta.start_deg, meta.deg_per_column,
				 fit_truth_blur_deg(&meta), &scan) ||
	    image_save(scanpng, &scan, &eb))
		goto out;
	struct stat st;
	if (stat(scanpng, &st) || sha256_file(scanpng, UINT64_MAX, dig)) {
		errbuf_set(&eb, -EIO, "%s: cannot hash", scanpng);
		goto out;
	}
	meta.texture_bytes = (uint64_t)st.st_size;
	sha256_to_hex(dig, meta.texture_sha256);
	meta.time_unix = 0;
	if (scanmeta_validate(&meta, &eb) || scanmeta_to_json(&meta, &mj))
		goto out;
	if (use_emu) {
		/* the perfect scan stays beside the real one for comparison */
		char exp_png[4096];
		struct image real = { 0 };
		char *real_json = NULL;

		snprintf(exp_png, sizeof(exp_png), "%s/texture_expected.png", out);
		if (rename(scanpng, exp_png) || write_text(out, "scan_expected.json", mj))
			goto out;
		if (emulator_scan(obj, png, columns, &meta, &real, &real_json)) {
			image_free(&real);
			goto out;
		}
		free(mj);
		mj = real_json;
		int bad = image_save(scanpng, &real, &eb);
		image_free(&real);
		if (bad)
			goto out;
		/* the daemon's metadata, verbatim (its geometry is the truth's) */
		op = (struct emu_optics){ .focal_mm = meta.camera.focal_mm,
			.pixel_pitch_um = meta.camera.pixel_pitch_um, .width = meta.camera.frame_width,
			.height = meta.camera.frame_height, .height_mm = meta.camera.height_mm,
			.radius_mm = meta.camera.radius_mm };
	}
	if (write_text(out, "scan.json", mj))
		goto out;
	fit_truth_project(&s, subj, &op, &meta, lm);
	char oracle[4096];
	snprintf(oracle, sizeof(oracle), "%s/oracle.obj", out);
	if (fit_truth_write_oracle(oracle, &s, &op, &meta, &eb))
		goto out;

	int nvis = 0;
	for (int i = 0; i < ANNOT_LANDMARKS; i++)
		nvis += lm[i].visible;
	cJSON *t = truth_json(&s, &meta, lm), *c68 = corr_json(lm, 1), *c34 = corr_json(lm, 2);
	rc = write_json(out, "truth.json", t) || write_json(out, "corr68.json", c68) ||
	     write_json(out, "corr34.json", c34);
	cJSON_Delete(t);
	cJSON_Delete(c68);
	cJSON_Delete(c34);
	if (!rc)
		printf("fit_truth: %s: %s subject %lu, %d of 68 landmarks visible\n", out, kind, seed,
		       nvis);
out:
	if (rc && eb.msg[0])
		fprintf(stderr, "fit_truth: %s\n", eb.msg);
	free(mj);
	emu_subject_free(subj);
	image_free(&tex);
	image_free(&scan);
	fit_truth_subject_free(&s);
	return rc ? 1 : 0;
}
