"""A PayloadRelease that forgets one store's mass once it is gone: the mass tests must fail."""

from vtol_fmus import vtol_payload_release


class PayloadRelease(vtol_payload_release.PayloadRelease):
    def _publish(self, phase) -> None:
        super()._publish(phase)
        if not (phase.left_attached and phase.right_attached):
            self.mass = phase.mass + 4.0
