"""Roads: ISO 8608 spectra, sine roads, sampled and measured profiles, spectra."""
