/* landmarks_mp_opencv.cpp - MediaPipe's face landmark network through OpenCV 4.6 dnn.
 *
 * Why this route: Debian bookworm packages no TFLite runtime, onnxruntime or
 * ncnn, and Arm NN 20.08 cannot parse PRELU. OpenCV's dnn (libopencv-dnn-dev,
 * ~4 MB over the core/imgproc already installed, also built for arm64 so the
 * station could run the same code) reads ONNX, so the flatbuffer is converted
 * once at build time (model/tflite2onnx.py); an in-project interpreter would
 * be new, unproven numerical code on the product's path. The converter's own
 * numpy interpreter of the flatbuffer stays as the test oracle
 * (tests/unit/test_landmarks_mp.c).
 */
#include <cerrno>
#include <cstring>
#include <string>
#include <sys/stat.h>

#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/dnn.hpp>

extern "C" {
#include "host/landmarks/landmarks_mp.h"
}

#ifndef LANDMARKS_MP_TREE_DIR
#define LANDMARKS_MP_TREE_DIR "models"
#endif

static cv::dnn::Net mp_net;
static std::string mp_loaded;

static bool mp_is_file(const std::string &p)
{
	struct stat st;
	return stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

extern "C" const char *landmarks_mp_runtime(void)
{
	return "opencv-dnn " CV_VERSION;
}

extern "C" int landmarks_mp_model_path(char *buf, size_t len, struct errbuf *eb)
{
	const char *env = getenv(LANDMARKS_MP_MODEL_ENV);
	std::string found;

	if (env && *env) {
		if (!mp_is_file(env))
			return errbuf_set(eb, -ENOENT, "%s: face landmark model not found (from $%s)",
					  env, LANDMARKS_MP_MODEL_ENV);
		found = env;
	} else {
		std::string tree = std::string(LANDMARKS_MP_TREE_DIR) + "/" + LANDMARKS_MP_MODEL_FILE;
		std::string sys = std::string(LANDMARKS_MP_SYSTEM_DIR) + "/" + LANDMARKS_MP_MODEL_FILE;
		if (mp_is_file(tree))
			found = tree;
		else if (mp_is_file(sys))
			found = sys;
		else
			return errbuf_set(eb, -ENOENT, "face landmark model not found: %s nor %s; "
					  "`make deps` and `make` fetch and convert it (or set $%s)",
					  tree.c_str(), sys.c_str(), LANDMARKS_MP_MODEL_ENV);
	}
	if (found.size() + 1 > len)
		return errbuf_set(eb, -ENAMETOOLONG, "face landmark model path too long");
	memcpy(buf, found.c_str(), found.size() + 1);
	return 0;
}

static int mp_load(struct errbuf *eb)
{
	char path[4096];
	int rc = landmarks_mp_model_path(path, sizeof(path), eb);

	if (rc)
		return rc;
	if (mp_loaded == path)
		return 0;
	try {
		cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
		mp_net = cv::dnn::readNetFromONNX(path);
		mp_net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
		mp_net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
	} catch (const std::exception &e) {
		mp_loaded.clear();
		std::string what = e.what();
		for (char &ch : what)
			if (ch == '\n')
				ch = ' ';
		return errbuf_set(eb, -EINVAL, "%s: cannot load the face landmark model: %.300s",
				  path, what.c_str());
	}
	if (mp_net.empty())
		return errbuf_set(eb, -EINVAL, "%s: empty network", path);
	mp_loaded = path;
	return 0;
}

extern "C" int landmarks_mp_infer(const float *rgb, float pts[LANDMARKS_MP_POINTS][3],
				  double *logit, struct errbuf *eb)
{
	const int n = LANDMARKS_MP_INPUT;
	int rc = mp_load(eb);

	if (rc)
		return rc;
	try {
		int dims[4] = { 1, 3, n, n };
		cv::Mat blob(4, dims, CV_32F);
		float *b = blob.ptr<float>();
		for (int y = 0; y < n; y++)
			for (int x = 0; x < n; x++)
				for (int c = 0; c < 3; c++)
					b[((size_t)c * n + y) * n + x] = rgb[((size_t)y * n + x) * 3 + c];
		mp_net.setInput(blob, "input");
		std::vector<cv::Mat> outs;
		std::vector<cv::String> names = { "conv2d_21", "conv2d_31" };
		mp_net.forward(outs, names);
		if (outs.size() != 2 || outs[0].total() != (size_t)LANDMARKS_MP_POINTS * 3 ||
		    outs[1].total() != 1)
			return errbuf_set(eb, -EINVAL, "%s: unexpected outputs (not MediaPipe's face "
					  "landmark model)", mp_loaded.c_str());
		const float *p = outs[0].ptr<float>();
		for (int i = 0; i < LANDMARKS_MP_POINTS; i++)
			for (int k = 0; k < 3; k++)
				pts[i][k] = p[3 * i + k];
		*logit = outs[1].ptr<float>()[0];
	} catch (const std::bad_alloc &) {
		return errbuf_set(eb, -ENOMEM, "face landmarks: out of memory");
	} catch (const std::exception &e) {
		std::string what = e.what();
		for (char &ch : what)
			if (ch == '\n')
				ch = ' ';
		return errbuf_set(eb, -EINVAL, "%s: inference failed: %.300s", mp_loaded.c_str(),
				  what.c_str());
	}
	return 0;
}
