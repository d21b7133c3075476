"""Study harnesses: work-precision benches (``ngsgel bench``) and the stress suite
(``ngsgel stress``)."""
