"""Reference matchers (adapters) for HardMatch. Heavy imports live inside each adapter module."""
