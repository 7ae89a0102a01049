# Filled in by the component's owner.
