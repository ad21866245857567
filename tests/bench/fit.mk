# tests/bench/fit.mk - the fit's truth harness (fit_truth: emulated subjects
# with known landmarks; fit_eval: a fitted model against them) and
# `make bench-fit`, the fit's figures on 6+ subjects -> $(BUILDDIR)/bench/fit.json.

BENCHES += fit
FIT_TOOLS := $(BUILDDIR)/tests/fit_truth $(BUILDDIR)/tests/fit_eval

$(BUILDDIR)/tests/fit_truth: $(OBJDIR)/tests/bench/fit_truth_main.o $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

$(BUILDDIR)/tests/fit_eval: $(OBJDIR)/tests/bench/fit_eval.o $(TEST_HELPER_OBJS) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

# built with the tests: tests/integration/fit_truth.sh runs them
all: $(FIT_TOOLS)
test-normal: $(FIT_TOOLS)

## bench-fit: the fit against the truth harness on 6+ subjects -> $(BUILDDIR)/bench/fit.json
bench-fit: $(FIT_TOOLS) $(BUILDDIR)/scanfit
	@mkdir -p $(BUILDDIR)/bench
	$(Q)BUILDDIR=$(abspath $(BUILDDIR)) SHARED_DIR=$(SHARED_DIR) /usr/bin/python3 tests/bench/fit_bench.py
