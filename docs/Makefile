# Minimal makefile for the Sphinx documentation of roacert.
#   make html          build everything, running the gallery examples (minutes)
#   make html-noplot   build the gallery pages without running the examples (CI;
#                      the same as SPHINX_GALLERY_PLOT=0 make html)
#   make clean         remove the build and the generated pages

SPHINXOPTS    ?= -W --keep-going
SPHINXBUILD   ?= python -m sphinx
SOURCEDIR     = .
BUILDDIR      = _build

.PHONY: help html html-noplot clean

help:
	@$(SPHINXBUILD) -M help "$(SOURCEDIR)" "$(BUILDDIR)" $(SPHINXOPTS)

html:
	@$(SPHINXBUILD) -M html "$(SOURCEDIR)" "$(BUILDDIR)" $(SPHINXOPTS)

html-noplot:
	@SPHINX_GALLERY_PLOT=0 $(SPHINXBUILD) -M html "$(SOURCEDIR)" "$(BUILDDIR)" $(SPHINXOPTS)

clean:
	rm -rf "$(BUILDDIR)" auto_examples generated sg_execution_times.rst
