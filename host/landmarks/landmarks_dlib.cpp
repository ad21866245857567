/* landmarks_dlib.cpp - 68-point landmark suggestion with dlib's face detector and shape predictor. */
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <fcntl.h>

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_transforms.h>
#include <dlib/serialize.h>

extern "C" {
#include "host/landmarks/landmarks.h"
}

/* Images smaller than this (longer side, px) are upsampled once: the HOG
 * detector finds faces down to about 80 px. */
#define LANDMARKS_UPSAMPLE_BELOW 1000

static bool landmarks_is_file(const std::string &p)
{
	struct stat st;
	return stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

static std::string landmarks_cache_dir()
{
	const char *x = getenv("XDG_CACHE_HOME");
	const char *h = getenv("HOME");
	if (x && *x)
		return std::string(x) + "/scanfit";
	return std::string(h && *h ? h : "/tmp") + "/.cache/scanfit";
}

static int landmarks_mkdir_p(const std::string &dir)
{
	for (size_t i = 1; i <= dir.size(); i++)
		if (i == dir.size() || dir[i] == '/') {
			std::string d = dir.substr(0, i);
			if (mkdir(d.c_str(), 0755) && errno != EEXIST)
				return -errno;
		}
	return 0;
}

/* bzip2 -dc src > tmp, then rename tmp -> dst. */
static int landmarks_bunzip(const std::string &src, const std::string &dst, struct errbuf *eb)
{
	std::string tmp = dst + ".tmp." + std::to_string(getpid());
	int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
	if (fd < 0)
		return errbuf_set(eb, -errno, "%s: cannot create: %s", tmp.c_str(), strerror(errno));
	pid_t pid = fork();
	if (pid == 0) {
		dup2(fd, 1);
		execlp("bzip2", "bzip2", "-dc", src.c_str(), (char *)NULL);
		_exit(127);
	}
	close(fd);
	int status = 0;
	if (pid < 0 || waitpid(pid, &status, 0) < 0 || !WIFEXITED(status) ||
	    WEXITSTATUS(status) != 0) {
		unlink(tmp.c_str());
		return errbuf_set(eb, -EIO, "%s: decompression with bzip2 failed", src.c_str());
	}
	if (rename(tmp.c_str(), dst.c_str())) {
		int e = errno;
		unlink(tmp.c_str());
		return errbuf_set(eb, -e, "%s: cannot rename: %s", dst.c_str(), strerror(e));
	}
	return 0;
}

extern "C" const char *landmarks_backend(void)
{
	return "dlib";
}

extern "C" int landmarks_model_path(char *buf, size_t len, struct errbuf *eb)
{
	const char *env = getenv(LANDMARKS_MODEL_ENV);
	std::string want = env && *env ? env : LANDMARKS_DEFAULT_MODEL;
	std::string found;

	if (landmarks_is_file(want)) {
		found = want;
	} else if (landmarks_is_file(want + ".bz2")) {
		std::string dir = landmarks_cache_dir();
		std::string base = want.substr(want.rfind('/') + 1);
		std::string cached = dir + "/" + base;
		if (!landmarks_is_file(cached)) {
			int rc = landmarks_mkdir_p(dir);
			if (rc)
				return errbuf_set(eb, rc, "%s: cannot create the cache directory",
						  dir.c_str());
			rc = landmarks_bunzip(want + ".bz2", cached, eb);
			if (rc)
				return rc;
		}
		found = cached;
	} else {
		return errbuf_set(eb, -ENOENT, "landmark model not found: %s (nor %s.bz2); "
				  "install libdlib-data or set %s", want.c_str(), want.c_str(),
				  LANDMARKS_MODEL_ENV);
	}
	if (found.size() + 1 > len)
		return errbuf_set(eb, -ENAMETOOLONG, "landmark model path too long");
	memcpy(buf, found.c_str(), found.size() + 1);
	return 0;
}

static void landmarks_to_dlib(const struct image *img, dlib::array2d<dlib::rgb_pixel> &out)
{
	out.set_size(img->height, img->width);
	for (int y = 0; y < img->height; y++)
		for (int x = 0; x < img->width; x++) {
			const uint8_t *p = img->pixels +
				((size_t)y * img->width + x) * img->channels;
			if (img->channels >= 3)
				out[y][x] = dlib::rgb_pixel(p[0], p[1], p[2]);
			else
				out[y][x] = dlib::rgb_pixel(p[0], p[0], p[0]);
		}
}

extern "C" int landmarks_detect(const struct image *img, const char *model,
				struct landmarks_result *out, struct errbuf *eb)
{
	char path[4096];
	int rc;

	if (!img || !img->pixels || img->width <= 0 || img->height <= 0 ||
	    (img->channels != 1 && img->channels != 3 && img->channels != 4))
		return errbuf_set(eb, -EINVAL, "landmarks: empty or unsupported image");
	if (!model) {
		rc = landmarks_model_path(path, sizeof(path), eb);
		if (rc)
			return rc;
		model = path;
	} else if (!landmarks_is_file(model)) {
		return errbuf_set(eb, -ENOENT, "%s: landmark model not found", model);
	}
	try {
		dlib::shape_predictor sp;
		dlib::deserialize(model) >> sp;
		if (sp.num_parts() != LANDMARKS_COUNT)
			return errbuf_set(eb, -EINVAL, "%s: predicts %lu points, not %d", model,
					  (unsigned long)sp.num_parts(), LANDMARKS_COUNT);
		dlib::frontal_face_detector det = dlib::get_frontal_face_detector();
		dlib::array2d<dlib::rgb_pixel> im;
		landmarks_to_dlib(img, im);
		double scale = 1;
		if (std::max(img->width, img->height) < LANDMARKS_UPSAMPLE_BELOW) {
			dlib::pyramid_up(im);
			scale = 2;
		}
		std::vector<dlib::rect_detection> dets;
		det(im, dets, 0.0);
		if (dets.empty())
			return errbuf_set(eb, -ESRCH, "landmarks: no face found in the %dx%d image",
					  img->width, img->height);
		size_t best = 0;
		for (size_t i = 1; i < dets.size(); i++)
			if (dets[i].detection_confidence > dets[best].detection_confidence)
				best = i;
		dlib::full_object_detection shape = sp(im, dets[best].rect);
		for (int i = 0; i < LANDMARKS_COUNT; i++) {
			/* dlib's pixel (x, y) is the pixel centre: + 0.5 in our convention */
			out->pts[i][0] = (shape.part(i).x() + 0.5) / scale;
			out->pts[i][1] = (shape.part(i).y() + 0.5) / scale;
		}
		const dlib::rectangle &r = dets[best].rect;
		out->box[0] = r.left() / scale;
		out->box[1] = r.top() / scale;
		out->box[2] = (r.right() + 1) / scale;
		out->box[3] = (r.bottom() + 1) / scale;
		out->confidence = dets[best].detection_confidence;
		out->nfaces = (int)dets.size();
	} catch (const std::bad_alloc &) {
		return errbuf_set(eb, -ENOMEM, "landmarks: out of memory");
	} catch (const std::exception &ex) {
		std::string what = ex.what();
		for (char &ch : what)
			if (ch == '\n')
				ch = ' ';
		while (!what.empty() && what.back() == ' ')
			what.pop_back();
		return errbuf_set(eb, -EINVAL, "%s: cannot use the landmark model: %s", model,
				  what.c_str());
	}
	return 0;
}
